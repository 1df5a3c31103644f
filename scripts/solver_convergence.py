#!/usr/bin/env python3
"""Error against the converged answer versus time (docs/measurements.md). Progressive refinement
is stopped after K shots (unconverged, so the ambient term applies where enabled), with and
without the ambient term and with overshooting 1.2; Gauss-Seidel after K sweeps. Each is
measured against its own converged answer (tolerance 1e-10): the largest relative difference of
any node's B, any channel. The last line is the systematic difference between the two converged
answers (raw hemicube rows vs the balanced matrix: the hemicube's reciprocity error).
Usage: scripts/solver_convergence.py [LEVEL] [PATCH_SIZE]   (needs ./build/baker)"""
import json, subprocess, sys

level = sys.argv[1] if len(sys.argv) > 1 else "data/cornell/cornell_box.gltf"
ps = sys.argv[2] if len(sys.argv) > 2 else "0.03"

def bake(*args):
    out = subprocess.run(["./build/baker", "bake", level, "--patch-size", ps, "--json", "--quiet", *args],
                         check=True, capture_output=True, text=True).stdout
    return json.loads(out)

def nodes(r):
    return {n["name"]: n["radiosity"] for n in r["nodes"] if "radiosity" in n}

def err(r, ref):
    return max(abs(a - b) / max(abs(b), 1e-12) for name, v in nodes(r).items() for a, b in zip(v, ref[name]))

ref_pr = nodes(bake("--tolerance", "1e-10", "--no-ambient"))
ref_gs = nodes(bake("--solver", "gauss-seidel", "--tolerance", "1e-10"))
print(f"Level {level}, patch size {ps}.\n")
print("| solver | stopped after | unshot / residual | max node error | form factors s | solve s |")
print("|---|---|---|---|---|---|")
configs = [("progressive + ambient", [], ref_pr), ("progressive, no ambient", ["--no-ambient"], ref_pr),
           ("progressive, overshoot 1.2, ambient", ["--overshoot", "1.2"], ref_pr)]
for name, extra, ref in configs:
    for k in [250, 1000, 2500, 5000, 10000, 20000]:
        r = bake("--tolerance", "1e-10", "--max-iterations", str(k), *extra)
        t, s = r["timings_s"], r["solver"]
        print(f"| {name} | {k} shots | {s['unshot_fraction']:.2e} | {err(r, ref):.2e} | {t['formfactors']:.2f} | {t['solve']:.3f} |")
for k in [1, 2, 4, 8, 16]:
    r = bake("--solver", "gauss-seidel", "--tolerance", "1e-10", "--max-iterations", str(k))
    t, s = r["timings_s"], r["solver"]
    print(f"| gauss-seidel | {k} sweeps | {s['residual']:.2e} | {err(r, ref_gs):.2e} | {t['formfactors']:.2f} | {t['solve']:.3f} |")
print(f"\nConverged progressive (raw rows) against converged Gauss-Seidel (balanced matrix): "
      f"max node difference {max(abs(a - b) / max(abs(b), 1e-12) for n, v in ref_pr.items() for a, b in zip(v, ref_gs[n])):.2e}.")
