#!/bin/bash
# The run-time-against-error benchmark of issue 5 (docs/accuracy.md): builds one demctl for
# every run (so that wall times compare), spins the two study cases up to their stationary
# flow, runs every variant from there one at a time at nice 10, then writes the CSV, the
# Markdown table and the plot. Re-running it continues where it stopped.
#
#   bench/accuracy/run_accuracy.sh [OUT]          OUT: runs, outside the tree (/work/accuracy-runs)
#   RESULTS=DIR ...                                 where the table goes (bench/accuracy/results)
#   ACCURACY_ARGS="--window 24" ...                 passed to accuracy.py spinup/run
#                                                   (defaults: docs/accuracy.md's runs)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
out=${1:-/work/accuracy-runs}
results=${RESULTS:-$here/results}
build=${BUILD:-$root/build-accuracy}
mkdir -p "$out"
# The engine of the commit, not of the working tree: the checkout is shared with people editing
# the engine, and a half-edited engine would be measured otherwise.
if [ ! -x "$build/client/demctl" ]; then
  rm -rf "$out/src" && mkdir -p "$out/src"
  git -C "$root" archive HEAD | tar -x -C "$out/src"
  git -C "$root" rev-parse HEAD > "$out/engine_commit.txt"
  cmake -S "$out/src" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF
  nice -n 10 ninja -C "$build" -j2 demctl
fi
# /usr/bin/python3: the Debian interpreter that sees python3-numpy, -h5py and -matplotlib.
py=(/usr/bin/python3 "$here/accuracy.py" --out "$out" --demctl "$build/client/demctl")
# shellcheck disable=SC2086
"${py[@]}" spinup ${ACCURACY_ARGS:-}
# shellcheck disable=SC2086
"${py[@]}" run ${ACCURACY_ARGS:-}
"${py[@]}" analyze --results "$results"
