#!/usr/bin/env bash
# Configures build-asan/, the one instrumented tree that both the ASan + UBSan test run
# (scripts/test_sanitize.sh asan) and the libFuzzer harnesses (scripts/fuzz.sh) build in, so that
# the libraries are compiled once for both: clang, -O1 -g1, -fsanitize=address,undefined and
# libFuzzer's coverage instrumentation (-fsanitize=fuzzer-no-link, RACER_FUZZ). A tree configured
# earlier with another compiler is reconfigured from scratch (CMake cannot switch compilers).
#   scripts/asan_tree.sh            (prints the tree's path)
set -euo pipefail
cd "$(dirname "$0")/.."
tree=build-asan
if [ -f "$tree/CMakeCache.txt" ] && ! grep -q '^CMAKE_CXX_COMPILER:.*clang++' "$tree/CMakeCache.txt"; then
  rm -rf "$tree/CMakeCache.txt" "$tree/CMakeFiles"
fi
launcher=()
command -v ccache >/dev/null && launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
CC=clang CXX=clang++ cmake -S . -B "$tree" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=-O1 -g1" -DRACER_BUILD_BENCHMARKS=OFF \
  -DRACER_SANITIZE=ON -DRACER_FUZZ=ON "${launcher[@]}" >/dev/null
echo "$tree"
