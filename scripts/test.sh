#!/usr/bin/env bash
# Command two: install what is missing, build everything with warnings as errors, run the
# whole test suite (Release), then again under AddressSanitizer + UBSan.
# BAKER_TEST_SANITIZE=0 skips the sanitizer pass (for a quick local run; CI runs both).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
jobs=$(nproc)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=ON -DBAKER_WERROR=ON >/dev/null
cmake --build build -j"$jobs"
(cd build && ctest --output-on-failure -j"$jobs" -L unit)
if [ "${BAKER_TEST_SANITIZE:-1}" != "0" ]; then
  cmake -S . -B build-asan -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBUILD_TESTING=ON -DBAKER_WERROR=ON \
    -DBAKER_SANITIZE=address,undefined -DBAKER_BENCH=OFF >/dev/null
  cmake --build build-asan -j"$jobs"
  (cd build-asan && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
    LSAN_OPTIONS="suppressions=$PWD/../tests/lsan.supp" ctest --output-on-failure -j"$jobs" -L unit)
fi
