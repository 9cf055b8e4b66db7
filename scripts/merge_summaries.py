#!/usr/bin/python3
"""One sweep table from several summary.csv files (demctl sweep or demctl summarize): the
sweep's own table, then the extra angles and the reruns submitted beside it.

    /usr/bin/python3 scripts/merge_summaries.py BASE.csv [MORE.csv ...] -o OUT.csv

A case is (width, length, holdup, inclination_deg). A row of a later file replaces the row of
the same case from an earlier one (a rerun with a longer maximum replaces the first run; the
replaced row's name is printed), and a new case is added. Only SUCCEEDED rows are kept. The
column `source` names the file each row came from. Columns are the union, in the order first
seen; a file without a column leaves it empty. Feed the result to scripts/plot_sweep.py or
scripts/summary_table.py.
"""
import argparse
import csv
import sys


def case_key(row):
    try:
        return tuple(round(float(row[k]), 6) for k in ("width", "length", "holdup", "inclination_deg"))
    except (KeyError, ValueError) as error:
        raise SystemExit(f"merge_summaries: row '{row.get('name', '?')}' lacks a number in {error}")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("tables", nargs="+", help="summary.csv files, earliest first")
    parser.add_argument("-o", "--out", required=True, help="the merged CSV")
    args = parser.parse_args()

    columns, merged = [], {}
    for path in args.tables:
        try:
            with open(path, newline="") as handle:
                reader = csv.DictReader(handle)
                for column in reader.fieldnames or []:
                    if column not in columns:
                        columns.append(column)
                for row in reader:
                    if row.get("state") != "SUCCEEDED":
                        continue
                    key = case_key(row)
                    if key in merged:
                        print(f"{row['name']} ({path}) replaces {merged[key]['name']} "
                              f"({merged[key]['source']})")
                    row["source"] = path
                    merged[key] = row
        except OSError as error:
            raise SystemExit(f"merge_summaries: cannot read {path}: {error.strerror}")
    columns.append("source")
    with open(args.out, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=columns, restval="")
        writer.writeheader()
        for key in sorted(merged):
            writer.writerow(merged[key])
    print(f"{len(merged)} cases in {args.out}")


if __name__ == "__main__":
    sys.exit(main())
