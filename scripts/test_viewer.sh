#!/usr/bin/env bash
# Builds and runs the run-viewer and plot tests: headless Debian chromium renders a synthetic
# view.html (skips with a message when chromium or the bundled three.js is missing).
set -euo pipefail
cd "$(dirname "$0")/.."
build=${RACER_BUILD_DIR:-build}
[ -f "$build/CMakeCache.txt" ] || cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release
cmake --build "$build" -j"$(nproc)" --target viewer_test figure_test
"$build/bin/figure_test"
"$build/bin/viewer_test"
