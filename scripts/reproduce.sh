#!/usr/bin/env bash
# The study's sweep through the service (issue 9; docs/reproduction.md).
#
#   scripts/reproduce.sh BUILD [--data DIR] [--out DIR] [--port N] [--holdups 4,6,8]
#                              [--thetas 20,...,50] [--base CASE] [--checkpoint-steps N]
#                              [--slots N] [--set FIELD=VALUE]... [--analysis DEMCTL]
#
# --analysis DEMCTL: a demctl of a later build than BUILD's (the analysis may have changed since
# the sweep's engine was built): after each stage it tabulates the sweep again with
# `summarize --reanalyze` into OUT/reanalyzed/ and draws the sweep figures from that table
# (OUT/fig/reanalyzed_sweep_*, and _fitted_* with V_L from the fits). The runs are not touched.
#
# BUILD is a build folder holding server/demd and client/demctl (this script builds nothing:
# a sweep must keep one engine from start to end). Run it again after it or its server was
# killed: demd restarts on the same data folder, running jobs resume from their checkpoints,
# finished ones are kept, and demctl sweep re-submits the same request ids (digests of the
# cases), so no job is run twice.
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
build=""
analysis=""
data=/work/sweep/data
out=/work/sweep/w34
port=50091
holdups=4,6,8
thetas=20,25,30,35,40,45,50
base="$here/examples/study/sweep_base.toml"
checkpoint_steps=20000
slots=1  # cases run at once, one thread each: the second core when the machine is free
extra=()

usage() { sed -n '4,7p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 64; }
while (($#)); do
  case "$1" in
    --data) data=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --port) port=$2; shift 2 ;;
    --holdups) holdups=$2; shift 2 ;;
    --thetas) thetas=$2; shift 2 ;;
    --base) base=$2; shift 2 ;;
    --checkpoint-steps) checkpoint_steps=$2; shift 2 ;;
    --slots) slots=$2; shift 2 ;;
    --set) extra+=(--set "$2"); shift 2 ;;
    --analysis) analysis=$2; shift 2 ;;
    -h|--help) usage ;;
    -*) echo "reproduce.sh: unknown option $1" >&2; usage ;;
    *) [[ -z $build ]] || usage; build=$1; shift ;;
  esac
done
[[ -n $build ]] || usage
build=$(cd "$build" && pwd)
demd=$build/server/demd
demctl=$build/client/demctl
for exe in "$demd" "$demctl" ${analysis:+"$analysis"}; do
  [[ -x $exe ]] || { echo "reproduce.sh: no $exe (build it first)" >&2; exit 66; }
done
if [[ -n $analysis ]]; then
  "$analysis" summarize --help 2>/dev/null | grep -q -- --reanalyze ||
    { echo "reproduce.sh: $analysis has no summarize --reanalyze (db07134 or later)" >&2; exit 64; }
fi
mkdir -p "$data" "$out/fig"
data=$(cd "$data" && pwd)
out=$(cd "$out" && pwd)
# The server's pid and log live beside its data folder, not in it: the folder is demd's own.
state=$(dirname "$data")/$(basename "$data")
pidfile=$state.demd.pid
server=127.0.0.1:$port
ctl=("$demctl" --server "$server")

say() { printf '%s reproduce: %s\n' "$(date -u +%FT%TZ)" "$*"; }

serving() { "${ctl[@]}" health >/dev/null 2>&1; }

# A server on the port that is not ours on this data folder would take the jobs into another
# store; refuse rather than guess.
ours() {
  [[ -f $pidfile ]] || return 1
  local pid; pid=$(<"$pidfile")
  [[ -r /proc/$pid/cmdline ]] || return 1
  tr '\0' ' ' <"/proc/$pid/cmdline" | grep -q -- "--data $data --"
}

start_server() {
  if serving; then
    ours || { echo "reproduce.sh: $server is served by a demd that is not on $data" \
                   "(pid file $pidfile); pick another --port" >&2; exit 69; }
    say "demd $(<"$pidfile") already serves $server on $data"
    return
  fi
  say "starting demd on $data at $server (log $state.demd.log)"
  # nice 19: the machine's other core users (benchmarks) come first. setsid: the server
  # outlives this script, so a killed sweep client loses nothing.
  nohup nice -n 19 setsid "$demd" --listen "$server" --data "$data" --slots "$slots" \
      --checkpoint-steps "$checkpoint_steps" >>"$state.demd.log" 2>&1 </dev/null &
  echo $! >"$pidfile"
  for _ in $(seq 1 60); do
    serving && { say "demd $(<"$pidfile") serving"; return; }
    kill -0 "$(<"$pidfile")" 2>/dev/null || break
    sleep 1
  done
  echo "reproduce.sh: demd did not come up; see $state.demd.log" >&2
  exit 69
}

# Figures of every finished result not drawn yet, then of the sweep's table.
plot_all() {
  local h5 name
  for h5 in "$out"/*.h5; do
    [[ -e $h5 ]] || continue
    name=$(basename "$h5" .h5)
    if [[ ! -e $out/fig/$name.done || $h5 -nt $out/fig/$name.done ]]; then
      "$demctl" plot "$h5" -o "$out/fig/$name" && touch "$out/fig/$name.done" ||
        say "plot $name failed (exit $?)"
    fi
  done
  # v_x(z) and phi(z) of every angle of one holdup on one axes (the issue asks it at H~ = 8).
  local h files
  for h in "${holdup_list[@]}"; do
    files=("$out"/*_holdup"$h".h5)
    if ((${#files[@]} > 1)) && [[ -e ${files[0]} ]]; then
      "$demctl" plot "${files[@]}" -o "$out/fig/holdup${h}_all" || say "plot of H~ = $h failed"
    fi
  done
  if [[ -s $out/summary.csv ]]; then
    "$demctl" plot --sweep "$out/summary.csv" -o "$out/fig/sweep" || say "plot --sweep failed"
  fi
  if [[ -n $analysis ]]; then
    "$analysis" --server "$server" summarize "$out" -o "$out/reanalyzed" --reanalyze >/dev/null &&
      "$analysis" plot --sweep "$out/reanalyzed/summary.csv" -o "$out/fig/reanalyzed_sweep" &&
      "$analysis" plot --sweep "$out/reanalyzed/summary.csv" -o "$out/fig/reanalyzed_sweep_fitted" \
          --velocity fit || say "reanalysis with $analysis failed (exit $?)"
  fi
}

start_server
say "jobs on the server before the sweep: $("${ctl[@]}" list 2>/dev/null | wc -l)"

# Cumulative stages (H~ = 4, then 4 and 6, ...) into one folder: the cheapest holdup ends first,
# and after each stage summary.csv and the figures cover every case done so far. A case keeps
# its name and request id from stage to stage, and files already fetched are not fetched again.
IFS=, read -r -a holdup_list <<<"$holdups"
stage=""
for h in "${holdup_list[@]}"; do
  stage=${stage:+$stage,}$h
  say "sweep over H~ = $stage, theta = $thetas"
  set +e
  # theta first: the first --set varies fastest, so cases run holdup by holdup.
  "${ctl[@]}" sweep "$base" "${extra[@]}" --set "scene.inclination_deg=$thetas" \
      --set "scene.holdup=$stage" -o "$out"
  rc=$?
  set -e
  case $rc in
    0) ;;
    1) say "some cases of H~ = $stage did not succeed (summary.csv says which)" ;;
    *) say "sweep stopped with exit $rc; rerun this script to continue"; exit "$rc" ;;
  esac
  plot_all
done
say "done: $out/summary.csv, figures in $out/fig"
