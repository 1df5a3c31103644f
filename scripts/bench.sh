#!/usr/bin/env bash
# Builds and runs the benchmarks (Release): hemicubes per second (Google Benchmark) and the
# form-factor accuracy-versus-time tables of docs/measurements.md. Not part of the test suite.
# Usage: scripts/bench.sh [--quick]
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=ON -DBAKER_BENCH=ON >/dev/null
cmake --build build -j"$(nproc)" --target hemicube_bench ff_accuracy bsp_bench baker
./build/bench/hemicube_bench --benchmark_min_time=0.5
./build/bench/ff_accuracy "$@"
BAKER_SOURCE_DIR=$PWD ./build/bench/bsp_bench
