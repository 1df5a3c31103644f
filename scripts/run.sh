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
echo "Look at $out/preview.png first (the baked level from its camera), open $out/baked.glb in any"
echo "glTF viewer (the baked light, lightmap UVs in TEXCOORD_1), $out/lightmap_0.exr holds the"
echo "irradiance atlas (linear H) and $out/report.json everything measured (SPEC.md keys)."
echo "'baker compare $level -o $out' adds the three solvers side by side and convergence.svg."
