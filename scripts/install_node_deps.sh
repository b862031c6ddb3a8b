#!/usr/bin/env bash
# Installs the Node.js packages of the MAVLink interop test (tests/link/node: node-mavlink, pinned
# by package-lock.json) with `npm ci`. Needs nodejs and npm (scripts/install_deps.sh). Without
# them, or without this step, tests/link/node_interop_test skips and says why.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
node_dir="$here/tests/link/node"
if ! command -v npm >/dev/null 2>&1; then
  echo "install_node_deps: npm not found (scripts/install_deps.sh installs nodejs and npm)" >&2
  exit 1
fi
cd "$node_dir"
npm ci --no-audit --no-fund
echo "install_node_deps: node-mavlink installed in $node_dir/node_modules" >&2
