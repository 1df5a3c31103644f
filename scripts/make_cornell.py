#!/usr/bin/env python3
"""Makes data/cornell/cornell_box.gltf (open at the front, as measured) and
cornell_box_closed.gltf (a white front wall and block bottoms added, so that every object is a
closed solid: for conservation tests and the solid BSP) from the Cornell
University measured box data in ../shared/data/cornell/cornell_box_data.txt.

Geometry: the measured numbers in millimetres, written in metres (glTF's unit). The light quad
lies in the ceiling's plane, so the ceiling is built with a hole where the light is (as in the
real box) instead of overlapping it. Faces are oriented so their fronts (CCW side) face into the
room, and the blocks' faces outwards.

Reflectance: the published linear-RGB values (Cardenas & McGuire 2011), which are the usual
conversion of these same spectra. A proper spectral->RGB conversion needs the CIE colour
matching functions, which are not shipped here; instead the script checks the RGB values against
plain band averages of the measured spectra (B 400-500, G 500-600, R 600-700 nm) and fails if
they differ by more than 0.11 (a flat band average undershoots a paint whose reflectance peaks
inside the band: green reaches 0.48 at 528 nm but is 0.25-0.29 at 500 and 580 nm, so its flat G
average is 0.35 against the CIE-weighted 0.45; white and red agree within 0.03).

Emission: the light's measured relative spectrum (400:0, 500:8, 600:15.6, 700:18.4) has band
averages in the ratio of McGuire's Ke (17, 12, 4); that ratio is kept and scaled so that the
floor point straight below the light's centre receives a channel-mean direct irradiance of
1 W/m^2 (E * F, F the analytic differential-area-to-rectangle form factor), a sensible exposure.

Usage: make_cornell.py SHARED_CORNELL_DIR OUT_DIR
"""
import base64
import json
import math
import os
import struct
import sys


def parse(path):
    geometry, refl, emission = [], [], []
    section = None
    for raw in open(path):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if line.startswith("["):
            section = line.strip("[]").split("]")[0]
            continue
        f = line.split()
        if section == "geometry":
            nums = [float(x) for x in f[2:]]
            geometry.append((f[0], f[1], [nums[i:i + 3] for i in range(0, 12, 3)]))
        elif section == "reflectance":
            refl.append([float(x) for x in f])
        elif section == "light" and f[0] == "emission":
            emission.append((float(f[1]), float(f[2])))
    return geometry, refl, emission


def sub(a, b): return [a[i] - b[i] for i in range(3)]
def cross(a, b): return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
def dot(a, b): return sum(a[i] * b[i] for i in range(3))


def oriented(quad, toward):
    """Quad vertices ordered so the CCW normal points toward `toward` (a point)."""
    n = cross(sub(quad[1], quad[0]), sub(quad[2], quad[0]))
    c = [sum(v[i] for v in quad) / 4 for i in range(3)]
    return quad if dot(n, sub(toward, c)) > 0 else quad[::-1]


def oriented_away(quad, center):
    n = cross(sub(quad[1], quad[0]), sub(quad[2], quad[0]))
    c = [sum(v[i] for v in quad) / 4 for i in range(3)]
    return quad if dot(n, sub(c, center)) > 0 else quad[::-1]


def band_average(refl, col, lo, hi):
    vals = [r[col] for r in refl if lo <= r[0] < hi or (hi == 700 and r[0] == 700)]
    return sum(vals) / len(vals)


def ff_point_to_corner_rect(a, b, c):
    """Differential area to a parallel rectangle a x b at height c, the normal through one of
    its corners (Howell's catalogue, B-3)."""
    A, B = a / c, b / c
    return (A / math.sqrt(1 + A * A) * math.atan(B / math.sqrt(1 + A * A)) +
            B / math.sqrt(1 + B * B) * math.atan(A / math.sqrt(1 + B * B))) / (2 * math.pi)


def main():
    src, out_dir = sys.argv[1], sys.argv[2]
    geometry, refl, emission = parse(os.path.join(src, "cornell_box_data.txt"))
    rgb = {"white": [0.725, 0.71, 0.68], "red": [0.63, 0.065, 0.05], "green": [0.14, 0.45, 0.091]}
    cols = {"white": 1, "green": 2, "red": 3}
    for name, col in cols.items():
        bands = [band_average(refl, col, 600, 700), band_average(refl, col, 500, 600),
                 band_average(refl, col, 400, 500)]
        diff = max(abs(bands[i] - rgb[name][i]) for i in range(3))
        print(f"{name}: published RGB {rgb[name]}, spectral band averages "
              f"{[round(x, 3) for x in bands]}, largest difference {diff:.3f}")
        if diff > 0.11:
            sys.exit(f"make_cornell: {name} RGB disagrees with its spectrum by {diff:.3f}")

    quads = {}
    for name, mat, q in geometry:
        quads.setdefault(name, []).append((mat, [[x / 1000.0 for x in v] for v in q]))
    room_center = [0.278, 0.2744, 0.2796]
    light = quads["light"][0][1]
    lx0, lx1 = min(v[0] for v in light), max(v[0] for v in light)
    lz0, lz1 = min(v[2] for v in light), max(v[2] for v in light)
    ly = light[0][1]

    # Emission scale: channel-mean irradiance 1 W/m^2 at the floor below the light's centre.
    cx, cz = (lx0 + lx1) / 2, (lz0 + lz1) / 2
    hx, hz = (lx1 - lx0) / 2, (lz1 - lz0) / 2
    F = 4 * ff_point_to_corner_rect(hx, hz, ly)
    ratio = [17.0, 12.0, 4.0]
    strength = 1.0 / F / (sum(ratio) / 3) * ratio[0]
    factor = [r / ratio[0] for r in ratio]
    print(f"light: F(floor centre -> light) = {F:.6f}; E = {[round(f * strength, 3) for f in factor]} W/m^2")

    materials = [
        {"name": "white", "pbrMetallicRoughness": {"baseColorFactor": rgb["white"] + [1], "metallicFactor": 0}},
        {"name": "red", "pbrMetallicRoughness": {"baseColorFactor": rgb["red"] + [1], "metallicFactor": 0}},
        {"name": "green", "pbrMetallicRoughness": {"baseColorFactor": rgb["green"] + [1], "metallicFactor": 0}},
        {"name": "light", "pbrMetallicRoughness": {"baseColorFactor": [0.78, 0.78, 0.78, 1], "metallicFactor": 0},
         "emissiveFactor": factor,
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": strength}}},
    ]
    mat_index = {"white": 0, "red": 1, "green": 2, "light": 3}

    def objects(closed):
        objs = []  # (node name, material, [quads as CCW vertex lists])
        for name in ["floor", "back_wall", "left_wall", "right_wall"]:
            mat, q = quads[name][0]
            objs.append((name, mat, [oriented(q, room_center)]))
        # Ceiling with a hole for the light: four trapezoids between the outer and inner rings.
        outer = quads["ceiling"][0][1]
        outer = sorted(outer, key=lambda v: math.atan2(v[2] - cz, v[0] - cx))
        inner = sorted([[lx0, ly, lz0], [lx1, ly, lz0], [lx1, ly, lz1], [lx0, ly, lz1]],
                       key=lambda v: math.atan2(v[2] - cz, v[0] - cx))
        ring = [oriented([outer[k], outer[(k + 1) % 4], inner[(k + 1) % 4], inner[k]], room_center)
                for k in range(4)]
        objs.append(("ceiling", "white", ring))
        objs.append(("light", "light", [oriented(light, room_center)]))
        for block in ["short_block", "tall_block"]:
            faces = [q for _, q in quads[block]]
            pts = [v for f in faces for v in f]
            center = [sum(p[i] for p in pts) / len(pts) for i in range(3)]
            if closed:
                # The measured blocks have no bottom; the closed variant gives each one (the top
                # face dropped to y = 0) so every object is a closed solid (for the solid BSP).
                top = faces[0]
                faces = faces + [[[v[0], 0.0, v[2]] for v in top]]
            objs.append((block, "white", [oriented_away(f, center) for f in faces]))
        if closed:
            front = [[0, 0, 0], [0.5528, 0, 0], [0.556, 0.5488, 0], [0, 0.5488, 0]]
            objs.append(("front_wall", "white", [oriented(front, room_center)]))
        return objs

    for closed in (False, True):
        blob = bytearray()
        accessors, views, meshes, nodes = [], [], [], []
        for name, mat, faces in objects(closed):
            pos = []
            for f in faces:
                pos += [f[0], f[1], f[2], f[0], f[2], f[3]]  # two CCW triangles per quad
            offset = len(blob)
            for v in pos:
                blob += struct.pack("<3f", *v)
            views.append({"buffer": 0, "byteOffset": offset, "byteLength": 12 * len(pos), "target": 34962})
            lo = [min(v[i] for v in pos) for i in range(3)]
            hi = [max(v[i] for v in pos) for i in range(3)]
            accessors.append({"bufferView": len(views) - 1, "componentType": 5126, "count": len(pos),
                              "type": "VEC3", "min": lo, "max": hi})
            meshes.append({"name": name, "primitives": [{"attributes": {"POSITION": len(accessors) - 1},
                                                         "material": mat_index[mat]}]})
            nodes.append({"name": name, "mesh": len(meshes) - 1})
        # The Cornell camera: at (278, 273, -800) mm looking down +z; 35 mm lens, 25 mm film.
        cameras = [{"name": "cornell_camera", "type": "perspective",
                    "perspective": {"yfov": 2 * math.atan(12.5 / 35.0), "aspectRatio": 1.0,
                                    "znear": 0.01, "zfar": 10.0}}]
        if not closed:
            nodes.append({"name": "camera", "camera": 0, "translation": [0.278, 0.273, -0.8],
                          "rotation": [0, 1, 0, 0]})  # 180 degrees about y: -z view -> +z
        gltf = {
            "asset": {"version": "2.0", "generator": "baker scripts/make_cornell.py",
                      "copyright": "Geometry: Cornell University Program of Computer Graphics, "
                                   "measured Cornell box data. Colours: Cardenas & McGuire 2011, CC BY 3.0."},
            "extensionsUsed": ["KHR_materials_emissive_strength"],
            "scene": 0, "scenes": [{"name": "cornell_box", "nodes": list(range(len(nodes)))}],
            "nodes": nodes, "meshes": meshes, "materials": materials,
            "accessors": accessors, "bufferViews": views,
            "buffers": [{"byteLength": len(blob),
                         "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(blob)).decode()}],
        }
        if not closed:
            gltf["cameras"] = cameras
        name = "cornell_box_closed.gltf" if closed else "cornell_box.gltf"
        with open(os.path.join(out_dir, name), "w") as f:
            json.dump(gltf, f, indent=1)
        print(f"wrote {os.path.join(out_dir, name)}")


if __name__ == "__main__":
    main()
