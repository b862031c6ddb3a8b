#!/usr/bin/env bash
# Newcomer command 1: install what is missing, build, run the main job on its built-in default.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
scripts/build.sh
mkdir -p out
build/bin/racer plan config/problems/split_s_global.yaml | tee out/plan_split_s.json
