#!/usr/bin/env python3
"""Cost against patch count on one level (issue 15): bake it at several patch sizes with each
solver, then write a Markdown table and a log-log SVG with the fitted exponent of each solver.

    scripts/cost_growth.py LEVEL --patch-sizes 60,34,17,9 [--solvers hierarchical,progressive]
        [--sizes-for SOLVER=A,B,...] [--out DIR] [--timeout S] [--reference REF.json]
        [--baker build/baker]

Each bake is `baker bake LEVEL --solver S --patch-size P --no-lightmaps --json --quiet`; its
report gives the patches, form factors + solve (`timings_s`), the whole bake and
`memory_peak_mb`. A bake that runs past --timeout is recorded as stopped and the solver's larger
sizes are skipped. With --reference (a `baker reference LEVEL --json` report) each row also gets
the median and worst relative error of node B against it (non-emitting nodes, per channel,
nodes whose reference standard error is under 5%). The exponent is the least-squares slope of
log(form factors + solve) against log(patches). Reports are kept in DIR (default
cost_growth/), so a rerun with more sizes only bakes the new ones.
"""
import argparse
import json
import math
import os
import subprocess
import sys
import time


def bake(baker, level, solver, patch_size, path, timeout):
    if os.path.exists(path):
        with open(path) as f:
            return json.load(f), None
    cmd = [baker, "bake", level, "--solver", solver, "--patch-size", str(patch_size),
           "--no-lightmaps", "--json", "--quiet"]
    t0 = time.monotonic()
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=True)
    except subprocess.TimeoutExpired:
        return None, time.monotonic() - t0
    except subprocess.CalledProcessError as e:
        sys.exit(f"{' '.join(cmd)} failed ({e.returncode}): {e.stderr.strip()}")
    report = json.loads(out.stdout)
    report["wall_s"] = time.monotonic() - t0
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(report, f)
    os.replace(tmp, path)
    return report, None


def node_errors(report, reference):
    ref = {n["name"]: n for n in reference["nodes"]}
    errs = []
    for n in report["nodes"]:
        r = ref.get(n["name"])
        if r is None or max(r["emission"]) > 0:
            continue
        for c in range(3):
            t, se = r["radiosity"][c], r["radiosity_stderr"][c]
            if t > 0 and se / t <= 0.05:
                errs.append(abs(n["radiosity"][c] - t) / t)
    errs.sort()
    return (errs[len(errs) // 2], errs[-1]) if errs else (float("nan"), float("nan"))


def slope(points):
    xs = [math.log(n) for n, _ in points]
    ys = [math.log(t) for _, t in points]
    mx, my = sum(xs) / len(xs), sum(ys) / len(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sxx if sxx > 0 else float("nan")


def svg(series, path, title):
    """series: {solver: [(patches, seconds)]} on log-log axes, one colour each."""
    W, H, L, R, T, B = 640, 420, 70, 20, 30, 50
    pts = [p for s in series.values() for p in s]
    if not pts:
        return
    x0, x1 = math.floor(math.log10(min(n for n, _ in pts))), math.ceil(math.log10(max(n for n, _ in pts)))
    y0, y1 = math.floor(math.log10(min(t for _, t in pts))), math.ceil(math.log10(max(t for _, t in pts)))
    x1, y1 = max(x1, x0 + 1), max(y1, y0 + 1)
    X = lambda n: L + (math.log10(n) - x0) / (x1 - x0) * (W - L - R)
    Y = lambda t: H - B - (math.log10(t) - y0) / (y1 - y0) * (H - T - B)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
           'font-family="sans-serif" font-size="12">', '<rect width="100%" height="100%" fill="white"/>',
           f'<text x="{W / 2}" y="18" text-anchor="middle">{title}</text>']
    for e in range(x0, x1 + 1):
        out.append(f'<line x1="{X(10**e):.1f}" y1="{T}" x2="{X(10**e):.1f}" y2="{H - B}" stroke="#ddd"/>'
                   f'<text x="{X(10**e):.1f}" y="{H - B + 16}" text-anchor="middle">{10**e}</text>')
    for e in range(y0, y1 + 1):
        out.append(f'<line x1="{L}" y1="{Y(10.0**e):.1f}" x2="{W - R}" y2="{Y(10.0**e):.1f}" stroke="#ddd"/>'
                   f'<text x="{L - 6}" y="{Y(10.0**e) + 4:.1f}" text-anchor="end">{10.0**e:g} s</text>')
    out.append(f'<text x="{(L + W - R) / 2}" y="{H - 12}" text-anchor="middle">patches</text>')
    colours = ["#c0392b", "#2471a3", "#1e8449", "#7d3c98"]
    for k, (name, s) in enumerate(series.items()):
        col = colours[k % len(colours)]
        line = " ".join(f"{X(n):.1f},{Y(t):.1f}" for n, t in s)
        out.append(f'<polyline points="{line}" fill="none" stroke="{col}" stroke-width="2"/>')
        for n, t in s:
            out.append(f'<circle cx="{X(n):.1f}" cy="{Y(t):.1f}" r="3" fill="{col}"/>')
        label = f"{name}: n^{slope(s):.2f}" if len(s) > 1 else name
        out.append(f'<text x="{L + 10}" y="{T + 16 + 16 * k}" fill="{col}">{label}</text>')
    out.append("</svg>")
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        f.write("\n".join(out) + "\n")
    os.replace(tmp, path)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("level")
    ap.add_argument("--patch-sizes", required=True)
    ap.add_argument("--solvers", default="hierarchical,progressive")
    ap.add_argument("--sizes-for", action="append", default=[],
                    help="SOLVER=A,B,...: that solver's patch sizes instead of --patch-sizes")
    ap.add_argument("--out", default="cost_growth")
    ap.add_argument("--timeout", type=float, default=1500)
    ap.add_argument("--reference")
    ap.add_argument("--baker", default=os.path.join(os.path.dirname(__file__), "..", "build", "baker"))
    a = ap.parse_args()
    os.makedirs(a.out, exist_ok=True)
    reference = json.load(open(a.reference)) if a.reference else None
    sizes = [float(s) for s in a.patch_sizes.split(",")]
    own = {}
    for spec in a.sizes_for:
        name, _, values = spec.partition("=")
        own[name] = [float(v) for v in values.split(",")]
    rows, series = [], {}
    for solver in a.solvers.split(","):
        series[solver] = []
        for ps in own.get(solver, sizes):
            report, stopped = bake(a.baker, a.level, solver, ps, os.path.join(a.out, f"{solver}_{ps:g}.json"),
                                   a.timeout)
            if report is None:
                rows.append(f"| {solver} | {ps:g} | | stopped after {stopped:.0f} s | | | | |")
                break
            t = report["timings_s"]
            work = t.get("formfactors", 0.0) + t.get("solve", 0.0)
            n = report["scene"]["patches"]
            series[solver].append((n, work))
            links = report["solver"].get("links", "-")
            err = ""
            if reference:
                med, worst = node_errors(report, reference)
                err = f"{100 * med:.2f}% / {100 * worst:.1f}%"
            wall = report.get("wall_s", float("nan"))
            rows.append(f"| {solver} | {ps:g} | {n:,} | {work:.1f} s | {wall:.1f} s | "
                        f"{report.get('memory_peak_mb', float('nan')):,.0f} | {links if links == '-' else f'{links:,}'} | {err} |")
    table = ["| solver | patch size | patches | form factors + solve | wall | peak MB | links | node error median / worst |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"] + rows
    table.append("")
    for solver, s in series.items():
        if len(s) > 1:
            table.append(f"{solver}: form factors + solve grow as n^{slope(s):.2f} "
                         f"({s[0][0]:,} to {s[-1][0]:,} patches)")
    text = "\n".join(table) + "\n"
    with open(os.path.join(a.out, "growth.md"), "w") as f:
        f.write(text)
    svg(series, os.path.join(a.out, "growth.svg"), f"{os.path.basename(a.level)}: form factors + solve")
    print(text, end="")


if __name__ == "__main__":
    main()
