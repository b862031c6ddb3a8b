#!/usr/bin/env bash
# Builds the Python module (build/python/racer*.so) and the racer CLI, then runs the pytest
# suite in python/tests with Debian's python3 (python3-numpy, python3-pytest, pybind11-dev).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${RACER_BUILD_DIR:-build}
[ -f "$build/CMakeCache.txt" ] || cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release
jobs=$(nproc)
cmake --build "$build" -j"$jobs" --target racer_python racer
PYTHONPATH="$build/python" RACER_BINARY="$build/bin/racer" \
  /usr/bin/python3 -m pytest -q -p no:cacheprovider python/tests "$@"
