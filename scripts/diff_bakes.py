#!/usr/bin/env python3
"""Compares two bakes (or two `--json` reports) for a behaviour-preserving change.

Usage: scripts/diff_bakes.py [--ignore KEY]... BEFORE AFTER
BEFORE and AFTER are both output directories of `baker bake -o`, or both JSON files (a bake,
compare, sweep or info report). PNG and .glb files must be byte-identical, EXR pixels identical (idiff -fail 0); JSON must be equal
in every value except wall-clock times, which no two runs share. Prints one line per file and
exits 1 on the first kind of difference it finds anywhere.
"""
import json
import os
import subprocess
import sys

# Keys whose values are seconds measured on the clock, or the files that hold them.
TIME_KEYS = {"timings_s", "time_s", "write_s", "formfactor_time_s", "balance_time_s", "seconds",
             "link_time_s",
             "memory_peak_mb"}


def strip_times(v):
    if isinstance(v, dict):
        return {k: strip_times(x) for k, x in v.items() if k not in TIME_KEYS}
    if isinstance(v, list):
        return [strip_times(x) for x in v]
    return v


def first_difference(a, b, path="$"):
    if type(a) is not type(b):
        return f"{path}: {a!r} != {b!r}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}: only in {'after' if k in b else 'before'}"
            d = first_difference(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r} != {b!r}"


def compare_json(a, b, name):
    with open(a) as fa, open(b) as fb:
        ja, jb = strip_times(json.load(fa)), strip_times(json.load(fb))
    d = first_difference(ja, jb)
    print(f"{name}: {'identical (times aside)' if d is None else 'DIFFERS at ' + d}")
    return d is None


def compare_bytes(a, b, name):
    with open(a, "rb") as fa, open(b, "rb") as fb:
        same = fa.read() == fb.read()
    print(f"{name}: {'bit-identical' if same else 'DIFFERS'}")
    return same


def compare_pixels(a, b, name):
    r = subprocess.run(["idiff", "-fail", "0", "-warn", "0", a, b], capture_output=True, text=True)
    print(f"{name}: {'pixels bit-identical (idiff -fail 0)' if r.returncode == 0 else 'DIFFERS: ' + r.stdout.strip()}")
    return r.returncode == 0


def main():
    args = sys.argv[1:]
    while len(args) > 2 and args[0] == "--ignore":
        TIME_KEYS.add(args[1])  # a top-level or nested key left out, e.g. plan texts
        args = args[2:]
    if len(args) != 2:
        sys.exit(__doc__)
    before, after = args
    ok = True
    if os.path.isfile(before):
        ok = compare_json(before, after, os.path.basename(before))
    else:
        names = sorted(set(os.listdir(before)) | set(os.listdir(after)))
        for n in names:
            pa, pb = os.path.join(before, n), os.path.join(after, n)
            if not (os.path.isfile(pa) and os.path.isfile(pb)):
                print(f"{n}: only in {'after' if os.path.exists(pb) else 'before'}")
                ok = False
            elif n.endswith(".json"):
                ok = compare_json(pa, pb, n) and ok
            elif n.endswith(".exr"):
                # OpenEXR headers carry the write time (capDate): compare the pixels, exactly.
                ok = compare_pixels(pa, pb, n) and ok
            elif n.endswith(".png"):
                ok = compare_bytes(pa, pb, n) and ok
            elif n.endswith(".glb"):
                # The .glb embeds the report's exposure and atlas images, no times: compare bytes.
                ok = compare_bytes(pa, pb, n) and ok
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
