#!/usr/bin/env python3
"""Makes data/rooms/rooms.gltf: a flat of six rooms off a corridor, for the rule that leaves out
surfaces no light can reach (issue 7) and as a closed level with doorways for the solid BSP.

Built from cells of 0.5 m (y up, metres): every face between an open cell and a solid one is a
quad facing into the open cell, so the level is one closed, manifold mesh per material (walls
between rooms and the corridor are one cell thick). The corridor runs along x, 12 m x 1.5 m x
2.5 m, with three rooms of 3.5 m x 3.5 m on each side. Doorways (1 m x 2 m) join rooms S0, S1 and
N0 to the corridor; S2, N1 and N2 are shut. Lamps are 1 m x 1 m emitting ceiling panels in the
ceiling's plane (the ceiling has no face behind them): two in the corridor, one in S0, one in the
shut room N2. So S2 and N1 are sealed and dark, and a bake should say so and skip them.
A closed block of furniture stands on each room's floor (its bottom face in the floor's plane,
facing down, as in the closed Cornell box). One camera looks down the corridor.

Usage: make_rooms.py OUT_DIR
"""
import os
import sys

from quad_gltf import QuadGltf

CELL = 0.5
H = 5  # cells of height (2.5 m)


def cells():
    open_cells = set()

    def box(x0, x1, z0, z1, y1=H):
        for x in range(x0, x1):
            for z in range(z0, z1):
                for y in range(0, y1):
                    open_cells.add((x, y, z))

    box(0, 24, 8, 11)  # corridor, z in [4, 5.5) m
    rooms = {"S0": (0, 7, 0, 7), "S1": (8, 15, 0, 7), "S2": (16, 23, 0, 7),
             "N0": (0, 7, 12, 19), "N1": (8, 15, 12, 19), "N2": (16, 23, 12, 19)}
    for r in rooms.values():
        box(*r)
    # Doorways: two cells wide, four high, through the one-cell wall.
    for x, z in [(3, 7), (11, 7), (3, 11)]:
        box(x, x + 2, z, z + 1, 4)
    return open_cells, rooms


def faces(open_cells):
    """(corners, normal) per quad facing into an open cell from a solid neighbour."""
    out = []
    for (x, y, z) in sorted(open_cells):
        for axis in range(3):
            for side in (-1, 1):
                n = [x, y, z]
                n[axis] += side
                if tuple(n) in open_cells:
                    continue
                a, b = (axis + 1) % 3, (axis + 2) % 3
                quad = []
                for k in range(4):
                    p = [float(x), float(y), float(z)]
                    p[axis] += 1.0 if side > 0 else 0.0
                    p[a] += 1.0 if k in (1, 2) else 0.0
                    p[b] += 1.0 if k >= 2 else 0.0
                    quad.append([c * CELL for c in p])
                if side > 0:  # facing -axis: reverse to stay counter-clockwise from inside
                    quad = [quad[0], quad[3], quad[2], quad[1]]
                normal = [0.0, 0.0, 0.0]
                normal[axis] = -float(side)
                out.append((quad, normal, (x, y, z), axis, side))
    return out


def block(lo, hi):
    """A closed box, faces outward, as quads."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    return [
        [[x0, y1, z0], [x0, y1, z1], [x1, y1, z1], [x1, y1, z0]],  # top (+y)
        [[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]],  # bottom (-y)
        [[x0, y0, z0], [x0, y0, z1], [x0, y1, z1], [x0, y1, z0]],  # -x
        [[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]],  # +x
        [[x0, y0, z0], [x0, y1, z0], [x1, y1, z0], [x1, y0, z0]],  # -z
        [[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]],  # +z
    ]


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__)
    out_dir = sys.argv[1]
    open_cells, rooms = cells()
    # Lamp panels: 2 x 2 ceiling cells each (x, z of the lower corner cell).
    lamps = [(5, 9), (17, 9), (2, 2), (18, 15)]
    lamp_cells = {(x + i, H - 1, z + j) for (x, z) in lamps for i in range(2) for j in range(2)}

    groups = {"walls": [], "floor": [], "lamps": [], "blue": []}
    blue_room = rooms["N0"]
    for quad, normal, (x, y, z), axis, side in faces(open_cells):
        if axis == 1 and side > 0 and (x, y, z) in lamp_cells:
            groups["lamps"].append(quad)
        elif axis == 1 and side < 0:
            groups["floor"].append(quad)
        elif blue_room[0] <= x < blue_room[1] and blue_room[2] <= z < blue_room[3] and axis != 1:
            groups["blue"].append(quad)
        else:
            groups["walls"].append(quad)
    furniture = []
    for name, (x0, x1, z0, z1) in rooms.items():
        cx, cz = (x0 + x1) * CELL / 2, (z0 + z1) * CELL / 2
        furniture.append((name + "_table", block([cx - 0.6, 0.0, cz - 0.4], [cx + 0.6, 0.75, cz + 0.4])))
    materials = [
        {"name": "white_paint", "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.74, 0.7, 1], "metallicFactor": 0}},
        {"name": "oak_floor", "pbrMetallicRoughness": {"baseColorFactor": [0.45, 0.3, 0.18, 1], "metallicFactor": 0}},
        {"name": "lamp", "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.8, 0.8, 1], "metallicFactor": 0},
         "emissiveFactor": [1.0, 0.9, 0.75], "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 12.0}}},
        {"name": "blue_paint", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.35, 0.7, 1], "metallicFactor": 0}},
        {"name": "walnut", "pbrMetallicRoughness": {"baseColorFactor": [0.3, 0.18, 0.1, 1], "metallicFactor": 0}},
    ]
    material_of = {"walls": 0, "floor": 1, "lamps": 2, "blue": 3}

    out = QuadGltf("baker scripts/make_rooms.py", materials, ["KHR_materials_emissive_strength"])
    gltf = out.gltf

    for name, quads in groups.items():
        out.add_mesh(name, quads, material_of[name])
    for name, quads in furniture:
        out.add_mesh(name, quads, 4)
    # Camera at the corridor's west end, eye height, looking down +x (a rotation of -90 degrees
    # about y turns glTF's -z view direction to +x).
    gltf["cameras"] = [{"type": "perspective", "perspective": {"yfov": 0.9, "aspectRatio": 1.5, "znear": 0.05}}]
    out.add_node({"name": "corridor_camera", "camera": 0, "translation": [0.4, 1.6, 4.75],
                          "rotation": [0.0, -0.7071067811865476, 0.0, 0.7071067811865476]})
    out.write(os.path.join(out_dir, "rooms.gltf"))


if __name__ == "__main__":
    main()
