#!/usr/bin/env bash
# Runs every libFuzzer harness of fuzz/ for SECONDS each, one after another (the machine has two
# cores shared with other jobs). Builds them first in build-asan/ (scripts/asan_tree.sh: clang,
# ASan + UBSan and libFuzzer's coverage instrumentation), the tree of the ASan test run, so that
# CI compiles the libraries once for both.
# Seed corpora come from config/, datasets/sample and the test bags; findings (crash-*, leak-*,
# timeout-*, oom-*) are written to build-asan/findings/<harness>/ and make the script fail.
#   scripts/fuzz.sh [SECONDS=20] [HARNESS...]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-20}"
shift || true
root="$PWD"
tree=$(scripts/asan_tree.sh)
build_start=$(date +%s)
cmake --build "$tree" -j2 --target racer_fuzz
echo "fuzz.sh: build took $(( $(date +%s) - build_start )) s" >&2

harnesses=("$@")
if [ ${#harnesses[@]} -eq 0 ]; then
  for src in fuzz/*_fuzz.cpp; do harnesses+=("$(basename "$src" .cpp)"); done
fi

# Seeds per harness (directories or files); a harness without an entry starts empty.
seeds_for() {
  case "$1" in
    track_yaml_fuzz) echo config/tracks datasets/sample/track.yaml ;;
    quadrotor_yaml_fuzz) echo config/quadrotors datasets/sample/quadrotor.yaml ;;
    camera_yaml_fuzz) echo config/cameras datasets/sample/camera.yaml ;;
    planner_yaml_fuzz) echo config/planner.yaml config/planner_split_s.yaml ;;
    # Short problems only: a whole-track global plan (0.2 s in Release) takes 2-3 minutes in
    # this coverage-instrumented -O1 build, past the per-input timeout below.
    problem_yaml_fuzz) echo fuzz/seeds/problem config/problems/split_s_replan.yaml ;;
    traj_input_fuzz) echo fuzz/seeds/traj ;;
    tum_lists_fuzz) echo datasets/sample/depth.txt datasets/sample/groundtruth.txt ;;
    depth_image_fuzz) echo fuzz/seeds/depth_image "$(ls datasets/sample/depth/*.png | head -3)" ;;
    bag_reader_fuzz) echo "$tree/test_bags" ;;
    *) echo fuzz/seeds/"${1%_fuzz}" ;;
  esac
}

# Test bags for the bag reader's seeds (written with the rosbag Python API, as in tests/).
# /usr/bin/python3: the Debian python3-rosbag module (a python3 earlier in PATH may lack it).
if /usr/bin/python3 -c "import rosbag" 2>/dev/null && [ ! -f "$tree/test_bags/depth16.bag" ]; then
  /usr/bin/python3 tests/data/bags/make_bags.py datasets/sample "$tree/test_bags" --max-frames 2 >/dev/null
fi

failed=0
for h in "${harnesses[@]}"; do
  corpus="$tree/corpus/$h"
  findings="$tree/findings/$h"
  mkdir -p "$corpus" "$findings"
  for s in $(seeds_for "$h"); do
    if [ -d "$s" ]; then cp -n "$s"/* "$corpus"/ 2>/dev/null || true
    elif [ -f "$s" ]; then cp -n "$s" "$corpus"/ 2>/dev/null || true; fi
  done
  echo "fuzz.sh: $h for $seconds s ($(ls "$corpus" | wc -l) corpus files)" >&2
  # -timeout: one input may take at most 10 s (a hang is a finding); the problem harness runs
  # whole plans, and a mutated seed may plan a whole track (`horizon: all`: 2-3 minutes in this
  # build): 300 s. -rss_limit_mb: 2 GB.
  per_input=10
  [ "$h" = problem_yaml_fuzz ] && per_input=300
  if ! (cd "$findings" && "$root/$tree/bin/$h" -max_total_time="$seconds" -timeout="$per_input" \
        -rss_limit_mb=2048 -max_len=65536 -print_final_stats=1 "$root/$corpus" \
        >"$root/$tree/findings/$h.log" 2>&1); then
    echo "fuzz.sh: $h FAILED, see $tree/findings/$h.log and $findings/" >&2
    tail -30 "$tree/findings/$h.log" >&2
    failed=1
  else
    grep -E "^stat::number_of_executed_units|^stat::peak_rss_mb" "$tree/findings/$h.log" \
      | tr '\n' ' ' >&2
    echo >&2
  fi
done
exit $failed
