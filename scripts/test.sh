#!/usr/bin/env bash
# Newcomer command 2: install what is missing, build, run every test with ctest.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
scripts/install_node_deps.sh  # node-mavlink for the MAVLink interop test
scripts/build.sh
ctest --test-dir build --output-on-failure -j"$(nproc)" --timeout 600
