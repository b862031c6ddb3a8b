#!/usr/bin/env bash
# Installs the racer CMake package into a temporary prefix and builds + runs the consumer project
# in examples/ against it, outside the source tree (a fresh copy in a temporary directory).
# Uses its own build tree (build-install/, shared libraries, no tests) so that build/ is left
# alone. Extra arguments go to the racer configure step (e.g. -DCMAKE_CXX_COMPILER_LAUNCHER=ccache).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
build=${RACER_INSTALL_BUILD_DIR:-build-install}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
jobs=$(nproc)

cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=Release -DBUILD_SHARED_LIBS=ON -DBUILD_TESTING=OFF \
  -DRACER_BUILD_BENCHMARKS=OFF -DRACER_PYTHON=OFF "$@" >"$work/configure.log" \
  || { cat "$work/configure.log"; exit 1; }
cmake --build "$build" -j"$jobs" --target racer_core racer_planning racer_perception \
  racer_estimation racer_control racer_sim racer_datasets racer_runtime racer_harness racer_link
cmake --install "$build" --prefix "$work/prefix" >"$work/install.log"
for f in lib/cmake/racer/racerConfig.cmake lib/cmake/racer/racerConfigVersion.cmake \
    include/racer/planning/racing_optimizer.h; do
  [ -f "$work/prefix/$f" ] || { echo "test_install: $f not installed" >&2; exit 1; }
done

if grep -rq "$root" "$work/prefix/lib/cmake/racer"; then
  echo "test_install: the installed package refers to the source or build tree" >&2
  exit 1
fi

# The consumer sees only the installed tree: a copy of examples/ away from the sources.
cp -r examples "$work/example"
cmake -S "$work/example" -B "$work/example-build" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_PREFIX_PATH="$work/prefix" >"$work/example-configure.log" \
  || { cat "$work/example-configure.log"; exit 1; }
cmake --build "$work/example-build" -j"$jobs"
if grep -rq "$root" "$work/example-build/CMakeCache.txt"; then
  echo "test_install: the example build refers to the source tree" >&2
  exit 1
fi
# First frame of the sample dataset with its camera (datasets/sample/camera.yaml).
depth=datasets/sample/depth/$(ls datasets/sample/depth | sort | head -n 1)
"$work/example-build/plan_and_detect" "$depth" 337.2 337.2 319.5 239.5 1000
echo "test_install: ok (installed into a temporary prefix, example built and run)" >&2
