#!/usr/bin/env bash
# Command one: install what is missing, build baker (Release), and bake the default level.
# Usage: scripts/run.sh [OUTDIR]   (default out/cornell)
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j"$(nproc)" --target baker
level=data/cornell/cornell_box.gltf
out=${1:-out/cornell}
./build/baker info "$level"
echo
./build/baker bake "$level" -o "$out"
echo
echo "Look at $out/report.json (SPEC.md keys). Lightmaps, the baked .glb and preview.png are not"
echo "written yet (issue 6); 'baker compare $level -o $out' adds convergence.svg."
