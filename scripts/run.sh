#!/usr/bin/env bash
# Command one: install what is missing, build baker (Release), and run it on the default level.
# Usage: scripts/run.sh [OUTDIR]   (default out/cornell)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF >/dev/null
cmake --build build -j"$(nproc)" --target baker
level=data/cornell/cornell_box.gltf
./build/baker info "$level"
