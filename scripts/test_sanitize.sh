#!/usr/bin/env bash
# CI steps after scripts/test.sh:
#  1. ASan + UBSan over the whole test suite in build-asan/ (scripts/asan_tree.sh: clang, -O1,
#     the tree scripts/fuzz.sh builds its harnesses in; the racer binary the CLI tests run is
#     instrumented too), except the wall-clock tests and, unless RACER_SANITIZE_CAMPAIGNS=1,
#     the campaigns (both below).
#  2. TSan (RACER_TSAN=ON, -O1) over the multi-threaded tests in build-tsan/: the worker
#     pools, the replanner's candidate threads (racing_optimizer_test, `racer plan` local
#     replans, closed-loop runs), the live loop (grabber thread) and `racer live`.
# Suppressions in scripts/sanitizer/ cover third-party libraries only (see the files).
#   scripts/test_sanitize.sh [asan|tsan|all]   (default all)
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
which="${1:-all}"
jobs=2  # the CI machine has two cores
# Tests that assert wall-clock real-time behaviour of the racer binary (frames dropped, latency,
# a UDP vehicle keeping pace): a sanitizer's 2-15x slowdown breaks their premise, not the code.
# Their code runs instrumented in other tests: the live loop on simulated time (live_test),
# `racer live`'s options and errors, the MAVLink threads (flight_link_test,
# offboard_client_test). They run in the uninstrumented suite (scripts/test.sh).
RACER_SANITIZE_EXCLUDE='LiveCommand\.ReplayKeepsRealTime|LiveCommand\.TwiceOverloaded|LiveCommand\.SlowPlanner|LiveCommand\.DurationAndSpeed|SitlCommand\.SampleTrack'
# Campaigns: statistical accuracy runs over tens of seeds or scenes, replays of whole
# recordings and closed-loop laps. Instrumented they take 30-600 s each (estimation's fixed-size
# Eigen code runs ~100x slower under ASan + UBSan + coverage), together over an hour on 2 cores,
# so CI leaves them out; their code runs instrumented in the unit tests of the same files (one
# scene, one track, one short run). RACER_SANITIZE_CAMPAIGNS=1 runs them too (README
# "Reliability": the whole suite, measured locally).
RACER_SANITIZE_CAMPAIGNS_RE='PredictionAccuracy\.|PredictionError\.|ShortWindow\.DefaultTrackObjects|^Identification\.|StereoAccuracy\.|GateAccuracy\.|RecordReplay\.ReplayReproduces|RecordReplay\.ReplayOfAFlight|RecordReplay\.CommittedSampleDataset|ReplayBag\.BagsReplayToTheDetections|DepthCamera\.TorusMatchesBruteForce|Mpc\.TracksFiveMetre|GateDetectorScenes\.PolesSpheres|ClosedLoop\.|^Batch\.'
# What a run over the whole suite leaves out (ASan; TSan with "all"). A TSan target list runs
# every test of its executables but the wall-clock ones.
whole_suite_exclude="$RACER_SANITIZE_EXCLUDE"
[ "${RACER_SANITIZE_CAMPAIGNS:-0}" = 1 ] || whole_suite_exclude="$whole_suite_exclude|$RACER_SANITIZE_CAMPAIGNS_RE"
# Tests whose executables TSan builds and runs (RACER_TSAN_TARGETS, space-separated; "all" =
# the whole suite but what the ASan run leaves out). The default is the
# multi-threaded parts: the worker pool, the replanner's candidates (racing_optimizer_test), the
# planner's evaluation threads (racing_cost_test), batch runs, the renderer's rows, the live
# loop's grabber thread, `racer live` / `plan` / `simulate` / `fly` / `sitl` (planning thread,
# MAVLink threads) through the racer binary.
read -r -a tsan_targets <<< "${RACER_TSAN_TARGETS:-worker_pool_test racing_optimizer_test racing_cost_test batch_test depth_camera_test live_test live_command_test plan_command_test fly_command_test sitl_command_test flight_link_test offboard_client_test racer}"

supp="$PWD/scripts/sanitizer"
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
flags=(-DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1"
  -DRACER_BUILD_BENCHMARKS=OFF "${launcher[@]}")

step() { echo "test_sanitize: $1 took $(( $(date +%s) - $2 )) s" >&2; }

if [ "$which" = all ] || [ "$which" = asan ]; then
  start=$(date +%s)
  tree=$(scripts/asan_tree.sh)
  # Set before the build too: gtest test discovery runs each test executable at build time.
  export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1"
  export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
  export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$supp/ubsan.supp"
  cmake --build "$tree" -j"$jobs"
  step "ASan build" "$start"
  start=$(date +%s)
  ctest --test-dir "$tree" -E "$whole_suite_exclude" --output-on-failure -j"$jobs" \
    --timeout 900
  step "ASan + UBSan tests" "$start"
  unset ASAN_OPTIONS LSAN_OPTIONS UBSAN_OPTIONS
fi

if [ "$which" = all ] || [ "$which" = tsan ]; then
  start=$(date +%s)
  cmake -S . -B build-tsan "${flags[@]}" -DRACER_TSAN=ON >/dev/null
  # Set before the build too: gtest test discovery runs each test executable at build time.
  export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"
  tsan_exclude="$RACER_SANITIZE_EXCLUDE|_NOT_BUILT|python_tests"  # python: built with "all" only
  if [ "${tsan_targets[*]}" = all ]; then
    cmake --build build-tsan -j"$jobs"
    tsan_exclude="$whole_suite_exclude|_NOT_BUILT"
  else
    cmake --build build-tsan -j"$jobs" --target "${tsan_targets[@]}"
  fi
  step "TSan build" "$start"
  start=$(date +%s)
  # Only the executables above are built; ctest lists the others as *_NOT_BUILT.
  ctest --test-dir build-tsan -E "$tsan_exclude" --output-on-failure -j1 --timeout 900
  step "TSan tests" "$start"
fi
