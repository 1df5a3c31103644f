#!/usr/bin/env python3
"""Makes data/blocks/blocks.gltf: a closed level built the way people build them, from touching
boxes and faces cut anywhere, for the sealed-level flood fill (issue 13).

No edge count calls it closed: every face is cut into strips of different row counts (so one
strip's corners lie on its neighbour's edges: T-junctions everywhere), crates stand on the floor
and on each other with no bottom face, a crate against the back wall has no face there, two crates
touch side by side with both faces kept, a bench's top rests on its legs, the dividing wall is
three boxes touching the floor, the ceiling and the side walls, and the lamps lie on the ceiling
(fixtures touching it). It is sealed all the same: `baker info` finds no leak and picks
the solid BSP for shadows.

Layout (y up, metres): one shell 12.3 m x 3 m x 6 m facing in; the dividing wall at x = 8 .. 8.3
with a doorway 1 m wide and 2.2 m high at z = 2.5 .. 3.5 joins the workshop (x < 8) and the store
(x > 8.3). Lamps: a 1.2 m x 1.2 m ceiling panel in each room and a point light above the bench.
A camera in the workshop looks at the doorway. The lamps are fixtures touching the ceiling, not
panels lying on it: a face overlapping a coplanar face is sealed, but which of the two a
hemicube sees there is a tie of depths.

Usage: make_blocks.py OUT_DIR
"""
import os
import random
import sys

from quad_gltf import QuadGltf

W, H, D = 12.3, 3.0, 6.0  # shell: x, y (up), z


def rect(o, u, v, rng, cut=True):
    """Quads covering o + s u + t v (s, t in [0, 1]), facing cross(u, v), cut into 1-3 strips
    along u and each strip into its own 1-3 rows along v."""
    def cuts(n):
        c = sorted(rng.uniform(0.2, 0.8) for _ in range(n - 1))
        return [0.0] + c + [1.0]

    quads = []
    su = cuts(rng.randint(1, 3) if cut else 1)
    for i in range(len(su) - 1):
        sv = cuts(rng.randint(1, 3) if cut else 1)
        for j in range(len(sv) - 1):
            q = []
            for a, b in ((su[i], sv[j]), (su[i + 1], sv[j]), (su[i + 1], sv[j + 1]), (su[i], sv[j + 1])):
                q.append([o[k] + a * u[k] + b * v[k] for k in range(3)])
            quads.append(q)
    return quads


def box(lo, hi, rng, omit=(), inward=False):
    """A box's faces (outward, or inward for a shell), leaving out the named ones."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    X, Y, Z = [dx, 0, 0], [0, dy, 0], [0, 0, dz]
    faces = {  # (origin, u, v) with cross(u, v) outward
        "bottom": ([x0, y0, z0], X, Z), "top": ([x0, y1, z0], Z, X),
        "xlo": ([x0, y0, z0], Z, Y), "xhi": ([x1, y0, z0], Y, Z),
        "zlo": ([x0, y0, z0], Y, X), "zhi": ([x0, y0, z1], X, Y),
    }
    quads = []
    for name, (o, u, v) in faces.items():
        if name in omit:
            continue
        for q in rect(o, u, v, rng):
            quads.append(q[::-1] if inward else q)
    return quads


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out_dir = sys.argv[1]
    rng = random.Random(13)  # fixed: the file is the same every run
    groups = {}
    groups["shell"] = box([0, 0, 0], [W, H, D], rng, omit=("bottom",), inward=True)
    groups["floor"] = []
    for x0, x1 in ((0, 3.1), (3.1, 8.15), (8.15, W)):  # floor boards of their own widths
        groups["floor"] += [q[::-1] for q in rect([x0, 0, 0], [x1 - x0, 0, 0], [0, 0, D], rng)]
    # The dividing wall: three boxes touching the floor, ceiling and side walls.
    groups["divider"] = (box([8, 0, 0], [8.3, H, 2.5], rng)
                         + box([8, 0, 3.5], [8.3, H, D], rng, omit=("bottom", "top"))
                         + box([8, 2.2, 2.5], [8.3, H, 3.5], rng, omit=("top",)))
    groups["crates"] = (box([1.0, 0, 0.8], [2.0, 0.9, 1.8], rng, omit=("bottom",))          # on the floor
                        + box([1.2, 0.9, 1.0], [1.8, 1.5, 1.6], rng, omit=("bottom",))      # stacked on it
                        + box([2.0, 0, 0.9], [2.7, 0.7, 1.6], rng, omit=("bottom",))        # touching the first
                        + box([4.5, 0, 5.2], [5.7, 1.1, D], rng, omit=("bottom", "zhi"))    # against the back wall
                        + box([9.5, 0, 4.6], [11.0, 1.4, 5.6], rng, omit=("bottom",))       # in the store
                        + box([9.8, 1.4, 4.8], [10.6, 2.0, 5.4], rng, omit=("bottom",)))
    groups["bench"] = (box([3.5, 0.8, 2.0], [6.0, 0.9, 2.8], rng)                          # top on its legs
                       + box([3.6, 0, 2.1], [3.8, 0.8, 2.7], rng, omit=("bottom", "top"))
                       + box([5.7, 0, 2.1], [5.9, 0.8, 2.7], rng, omit=("bottom", "top")))
    # Lamps: fixtures 3 cm deep touching the ceiling (no top face), emitting from the bottom.
    groups["fixtures"] = []
    for name, (x, z) in (("lamp_workshop", (4.0, 2.4)), ("lamp_store", (9.6, 1.0))):
        lo, hi = [x, H - 0.03, z], [x + 1.2, H, z + 1.2]
        groups["fixtures"] += box(lo, hi, rng, omit=("top", "bottom"))
        groups[name] = box(lo, hi, rng, omit=("top", "xlo", "xhi", "zlo", "zhi"))

    materials = [
        {"name": "plaster", "pbrMetallicRoughness": {"baseColorFactor": [0.72, 0.7, 0.66, 1], "metallicFactor": 0}},
        {"name": "boards", "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.36, 0.22, 1], "metallicFactor": 0}},
        {"name": "crate_pine", "pbrMetallicRoughness": {"baseColorFactor": [0.62, 0.48, 0.3, 1], "metallicFactor": 0}},
        {"name": "bench_steel", "pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.32, 0.35, 1], "metallicFactor": 0}},
        {"name": "lamp", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0},
         "emissiveFactor": [1.0, 0.92, 0.8], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 10.0}}},
    ]
    material_of = {"shell": 0, "floor": 1, "divider": 0, "crates": 2, "bench": 3, "fixtures": 3,
                   "lamp_workshop": 4, "lamp_store": 4}

    out = QuadGltf("baker scripts/make_blocks.py", materials, ["KHR_materials_emissive_strength", "KHR_lights_punctual"])
    gltf = out.gltf

    for name, quads in groups.items():
        out.add_mesh(name, quads, material_of[name])
    gltf["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"name": "bench_bulb", "type": "point", "color": [1.0, 0.85, 0.6], "intensity": 4.0}]}}
    out.add_node({"name": "bench_bulb", "translation": [4.75, 1.9, 2.4],
                          "extensions": {"KHR_lights_punctual": {"light": 0}}})
    # Camera by the workshop's west wall at eye height, looking over the bench at the doorway
    # (+x, a little toward -z): glTF cameras look down -z, turned by -76 degrees about y.
    gltf["cameras"] = [{"type": "perspective", "perspective": {"yfov": 1.0, "aspectRatio": 1.5, "znear": 0.05}}]
    out.add_node({"name": "workshop_camera", "camera": 0, "translation": [0.4, 1.7, 4.8],
                          "rotation": [0.0, -0.615661475, 0.0, 0.788010754]})
    out.write(os.path.join(out_dir, "blocks.gltf"))


if __name__ == "__main__":
    main()
