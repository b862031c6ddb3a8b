#!/usr/bin/env bash
# Newcomer command 1: install what is missing, build, run the main job on its built-in default:
# the closed-loop simulation (perception, tracking, replanning, MPC) of the default track.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
scripts/build.sh
mkdir -p out
build/bin/racer simulate --seed 1 --out out/simulate
echo "run.sh: summary, log.csv and plot.png are in out/simulate/" >&2
