#!/usr/bin/env python3
"""Texel by texel, two bakes of one level against each other and, if given, a reference.

Usage: scripts/compare_lightmaps.py A.exr B.exr [REFERENCE.exr]
A and B are `lightmap_N.exr` of two `baker bake -o` runs with the same atlas (the same level and
texel size: --shadows bsp against embree, two builds). REFERENCE is `reference_N.exr` of
`baker reference LEVEL --texel-samples K -o DIR` for that atlas; its `reference_stderr_N.exr`
beside it says which texels it covers. Per texel the value is the sum of the three channels.

Prints, over the texels lit in A or B (and covered by the reference, if given):
- the level sums of A and B against the reference's;
- how many texels A and B differ at by more than 20%, and there the sums against the reference;
- how many texels move from A to B by more than 5%, and how many of those move towards the
  reference.
Pixels are read with `oiiotool --dumpdata` (openimageio-tools, installed by scripts/setup.sh).
"""
import os
import re
import subprocess
import sys

PIXEL = re.compile(r"Pixel \((\d+), (\d+)\): (\S+) (\S+) (\S+)")


def load(path):
    if not os.path.exists(path):
        sys.exit(f"compare_lightmaps: {path}: no such file")
    out = subprocess.run(["oiiotool", "--dumpdata", path], capture_output=True, text=True)
    if out.returncode != 0:
        sys.exit(f"compare_lightmaps: {path}: oiiotool could not read it: {out.stderr.strip()}")
    return {(int(m[1]), int(m[2])): float(m[3]) + float(m[4]) + float(m[5])
            for m in PIXEL.finditer(out.stdout)}


def percent(x, ref):
    return f"{100.0 * (x / ref - 1.0):+.2f}%" if ref > 0 else "n/a"


def main(argv):
    if len(argv) not in (3, 4):
        sys.exit(__doc__)
    a, b = load(argv[1]), load(argv[2])
    if a.keys() != b.keys():
        sys.exit("compare_lightmaps: the two atlases differ in size (not the same layout)")
    ref = load(argv[3]) if len(argv) == 4 else None
    if ref is not None:
        stderr = load(argv[3].replace("reference_", "reference_stderr_"))
        covered = {k for k in ref if ref[k] > 0 or stderr.get(k, 0) > 0}
    keys = [k for k in a if (a[k] > 0 or b[k] > 0) and (ref is None or k in covered)]
    print(f"texels lit in A or B{' and covered by the reference' if ref else ''}: {len(keys)}")
    if ref is not None:
        sr = sum(ref.get(k, 0.0) for k in keys)
        print(f"level sum against the reference: A {percent(sum(a[k] for k in keys), sr)}, "
              f"B {percent(sum(b[k] for k in keys), sr)}")
    differ = [k for k in keys if abs(a[k] - b[k]) > 0.2 * max(a[k], b[k])]
    line = f"A and B differ by more than 20% at {len(differ)} texels"
    if ref is not None and differ:
        dr = sum(ref.get(k, 0.0) for k in differ)
        line += (f"; there A {percent(sum(a[k] for k in differ), dr)}, "
                 f"B {percent(sum(b[k] for k in differ), dr)} against the reference")
    print(line)
    moved = [k for k in keys if abs(a[k] - b[k]) > 0.05 * max(a[k], b[k])]
    line = f"{len(moved)} texels move from A to B by more than 5%"
    if ref is not None:
        closer = sum(1 for k in moved if abs(b[k] - ref.get(k, 0.0)) < abs(a[k] - ref.get(k, 0.0)))
        line += f", {closer} of them towards the reference"
    print(line)


if __name__ == "__main__":
    main(sys.argv)
