#!/usr/bin/env bash
# Runs the whole test suite from a fresh clone: installs what is missing (Debian packages
# only), configures, builds and runs every ctest label. Extra arguments go to ctest, e.g.
#   scripts/test.sh -L unit        scripts/test.sh -LE stress
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
build_dir="${DEM_BUILD_DIR:-build}"
cmake -S . -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build "$build_dir"
ctest --test-dir "$build_dir" --output-on-failure --timeout 900 "$@"
