#!/usr/bin/env bash
# Builds the loader fuzz targets with clang + libFuzzer + ASan/UBSan and runs them: glTF, then
# Quake .map (each for SECONDS).
# Usage: scripts/fuzz.sh [SECONDS]   (default 600). Seeds: the levels in data/ and small tests;
# for .map, ericw-tools' test maps.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
CC=clang CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DBUILD_TESTING=OFF \
  -DBAKER_FUZZ=ON -DBAKER_SANITIZE=address,undefined >/dev/null
cmake --build build-fuzz -j"$(nproc)" --target gltf_fuzz map_fuzz
mkdir -p fuzz/corpus-run
cp -n data/cornell/*.gltf fuzz/seeds/* fuzz/corpus-run/ 2>/dev/null || true
./build-fuzz/fuzz/gltf_fuzz -max_total_time="${1:-600}" -max_len=65536 -timeout=10 \
  -rss_limit_mb=4096 -artifact_prefix=fuzz/ fuzz/corpus-run
mkdir -p fuzz/map-corpus-run
cp -n ../shared/data/quake-ericw/*.map fuzz/map-corpus-run/ 2>/dev/null || true
./build-fuzz/fuzz/map_fuzz -max_total_time="${1:-600}" -max_len=16384 -timeout=10 \
  -rss_limit_mb=4096 -artifact_prefix=fuzz/map- fuzz/map-corpus-run
