#!/usr/bin/env bash
# ThreadSanitizer over the engine's threaded paths (issue 4: "OpenMP threads without a data
# race"). GCC's libgomp is not instrumented, so TSan alone would see races in every barrier:
# the engine is built with clang and LLVM's OpenMP runtime, whose Archer tool hands TSan the
# OpenMP synchronisation (barriers, reductions, parallel regions) as happens-before edges.
#
#   scripts/tsan.sh [BUILD_DIR]     (default build-tsan; installs clang and libomp-14-dev)
#
# First a canary with a race on purpose must be reported; then the engine tests that run two
# threads (force loop with its spills onto the other thread's grains, walls, the fused kick and
# drift, with and without barriers between the threads (a thread kicking as soon as its own
# grains are done), a deep overlap stopping the run before the kicks, neighbour-list rebuilds,
# threaded, and the partition after them, checkpoint and resume) must run without a report.
# Exit 0 only if both hold.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh --tsan
build=${1:-build-tsan}
archer=/usr/lib/llvm-14/lib/libarcher.so
[[ -r $archer ]] || { echo "tsan.sh: no $archer (package libomp-14-dev)" >&2; exit 69; }
export OMP_TOOL_LIBRARIES=$archer
# Modules without instrumentation (libomp itself, gtest, HDF5) report nothing; a race report
# makes the process exit 66.
export TSAN_OPTIONS="ignore_noninstrumented_modules=1 exitcode=66 halt_on_error=0"

mkdir -p "$build"
clang++ -std=c++20 -O1 -g -fsanitize=thread -fopenmp=libomp tests/tsan/race_canary.cpp \
    -o "$build/race_canary"
set +e
"$build/race_canary" > "$build/race_canary.log" 2>&1
rc=$?
set -e
if [[ $rc -ne 66 ]] || ! grep -q "WARNING: ThreadSanitizer: data race" "$build/race_canary.log"; then
  echo "tsan.sh: the canary's race was not reported (exit $rc): the harness is blind" >&2
  cat "$build/race_canary.log" >&2
  exit 1
fi
echo "tsan.sh: canary race reported, as it must be"

CC=clang CXX=clang++ cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DDEM_SIMD=portable -DCMAKE_CXX_FLAGS="-fsanitize=thread" \
    -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=thread" > "$build/configure.log"
cmake --build "$build" --target engine_physics_tests engine_checkpoint_tests engine_unit_tests
threaded_physics='Reproducibility.SameCaseTwiceIsBitwiseIdentical:ContactHistory.CarriedAcrossRebuildsOnTwoThreadsAsOnOne:Reproducibility.TwoThreadsKickTheSameWithOrWithoutBarriers:Safety.DeepOverlapMidRunStopsBeforeTheKicksOnTwoThreads:Safety.NonFiniteForceMidCallFailsOnTwoThreadsAsOnOne:Reproducibility.ThreeThreadsStepTheSameInOneCallAsOneStepACall'
threaded_checkpoint='Checkpoint.TwoThreadsResumeIsBitwiseIdentical'
"$build/tests/engine/engine_physics_tests" --gtest_filter="$threaded_physics"
"$build/tests/engine/engine_checkpoint_tests" --gtest_filter="$threaded_checkpoint"
# The neighbour-list build split between 2, 3 and 8 threads.
"$build/tests/engine/engine_unit_tests" --gtest_filter='NeighbourList.HoldsExactlyThePairsWithinReachWhateverTheThreads'
echo "tsan.sh: no data race in the engine's threaded tests"
