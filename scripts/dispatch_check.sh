#!/usr/bin/env bash
# The dispatching build the container image makes (-DDEM_SIMD=dispatch: the engine for the
# x86-64 baseline, x86-64-v3 and x86-64-v4, the dynamic loader running the highest the CPU
# supports): builds dem-bench so and runs its ctest label `dispatch` (each level loads when
# asked, the best by default, and all give the same state bit for bit; the x86-64-v4 library's
# hot loops are vector code). The native build of
# scripts/test.sh carries one level and cannot check this. About three minutes.
#
#   scripts/dispatch_check.sh [BUILD_DIR]     (default build-dispatch)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build=${1:-build-dispatch}
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DDEM_SIMD=dispatch
cmake --build "$build" --target dem-bench
ctest --test-dir "$build" --output-on-failure --timeout 900 -L dispatch
