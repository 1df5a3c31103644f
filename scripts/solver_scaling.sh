#!/usr/bin/env bash
# Solver cost against accuracy and size (docs/measurements.md): `baker compare` on the Cornell
# box at four patch sizes (both solvers on one balanced matrix), and progressive refinement to
# 1% unshot on the Cornell box and on the shared interior level. Release build; needs ./build.
set -euo pipefail
cd "$(dirname "$0")/.."
b=./build/baker
out=$(mktemp -d)
echo "| level | patches | form factors s | Gauss-Seidel sweeps | GS s | progressive shots | progressive s | max rel diff |"
echo "|---|---|---|---|---|---|---|---|"
for ps in 0.1 0.05 0.03 0.022; do
  $b compare data/cornell/cornell_box.gltf --patch-size $ps --tolerance 1e-6 --json --quiet > "$out/c.json"
  python3 - "$out/c.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); c = r["compare"]
print(f"| cornell | {r['scene']['patches']} | {c['formfactor_time_s']:.2f} | {c['gauss_seidel']['iterations']} | "
      f"{c['gauss_seidel']['time_s']:.3f} | {c['progressive']['iterations']} | {c['progressive']['time_s']:.3f} | {c['max_rel_diff']:.1e} |")
PY
done
echo
echo "| level | patches | tolerance | shots | form factors s | solve s | total s |"
echo "|---|---|---|---|---|---|---|"
for spec in "data/cornell/cornell_box.gltf:0.05" "data/cornell/cornell_box.gltf:0.022" "../shared/data/interior/pandora-emissive.glb:0"; do
  level=${spec%%:*}; ps=${spec##*:}
  [ -f "$level" ] || continue
  args=(); [ "$ps" != 0 ] && args=(--patch-size "$ps")
  $b bake "$level" "${args[@]}" --tolerance 0.01 --json --quiet > "$out/b.json"
  python3 - "$out/b.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1])); t = r["timings_s"]
print(f"| {r['scene']['file'].split('/')[-1]} | {r['scene']['patches']} | 0.01 | {r['solver']['iterations']} | "
      f"{t['formfactors']:.2f} | {t['solve']:.2f} | {t['total']:.2f} |")
PY
done
