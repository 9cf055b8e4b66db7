#!/usr/bin/python3
"""The markdown table of docs/reproduction.md from a sweep's summary.csv (demctl sweep or
demctl summarize, best with --reanalyze): one row per SUCCEEDED case, sorted by holdup and
theta, with the regime, phi_max and the quantities it is read from, the window and both V_L
estimates.

    /usr/bin/python3 scripts/summary_table.py SUMMARY.csv [HOLDUPS]   # HOLDUPS: e.g. 4,6
"""
import csv
import sys
rows = [r for r in csv.DictReader(open(sys.argv[1])) if r['state'] == 'SUCCEEDED']
holdups = sys.argv[2].split(',') if len(sys.argv) > 2 else None
def f(r, k, fmt):
    try: return fmt % float(r[k])
    except (KeyError, ValueError): return '-'
print('| H~ | theta | regime | phi_max (z), 1 D | largest 0.5 D bin (z) | base_ratio | z_phi_max / h | secondary_strength | h | steady, t_steady | window | V_L (window mean) ± s.e. (std) | fit_V_L ± err | tau |')
print('|---|---|---|---|---|---|---|---|---|---|---|---|---|---|')
for r in sorted(rows, key=lambda r: (float(r['holdup']), float(r['inclination_deg']))):
    if holdups and r['holdup'] not in holdups: continue
    ts = '-' if r['steady'] == '0' else f(r, 't_steady', '%.0f')
    print(f"| {r['holdup']} | {r['inclination_deg']} | {r['regime']} | {f(r,'phi_max','%.3f')} ({f(r,'z_phi_max','%.2f')}) | {f(r,'phi_max_bin','%.3f')} ({f(r,'z_phi_max_bin','%.2f')}) | {f(r,'base_ratio','%.2f')} | {f(r,'peak_height','%.2f')} | {f(r,'secondary_strength','%.3f')} | {f(r,'bed_height','%.1f')} | {r['steady']}, {ts} | {f(r,'window_begin','%.0f')}-{f(r,'window_end','%.0f')} | {f(r,'V_L','%.3f')} ± {f(r,'V_L_stderr','%.3f')} ({f(r,'V_L_std','%.3f')}) | {f(r,'fit_V_L','%.3f')} ± {f(r,'fit_V_L_error','%.3f')} | {f(r,'tau','%.1f')} |")
