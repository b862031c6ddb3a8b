#!/usr/bin/env bash
# CI step after scripts/test.sh: the dataset and perception tests under AddressSanitizer and
# UndefinedBehaviorSanitizer (RACER_SANITIZE=ON), in build-asan/. Builds only those test targets
# (they do not run the racer binary), then `ctest -L 'datasets|perception'`.
# Suppressions in scripts/sanitizer/ cover third-party libraries only (see the files).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/install_deps.sh
start=$(date +%s)
cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DRACER_SANITIZE=ON \
  -DRACER_BUILD_BENCHMARKS=OFF >/dev/null
targets=()
for src in tests/datasets/*_test.cpp tests/perception/*_test.cpp; do
  targets+=("$(basename "$src" .cpp)")
done
cmake --build build-asan -j"$(nproc)" --target "${targets[@]}"
supp="$PWD/scripts/sanitizer"
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$supp/ubsan.supp"
ctest --test-dir build-asan -L 'datasets|perception' --output-on-failure -j"$(nproc)" --timeout 900
echo "test_sanitize: configure + build + tests took $(( $(date +%s) - start )) s" >&2
