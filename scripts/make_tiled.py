#!/usr/bin/env python3
"""Tiles a glTF binary level side by side: a big level made from a real one, for measuring what
a bake costs at a size no level here has (issue 15: "a 1M-triangle level (scale pandora up by
tiling it)").

Every node of the scene is copied once per tile (glTF nodes have one parent each, meshes are
shared, so the file grows only by its JSON), under a parent node that translates the tile by
its place on a COLS x ROWS grid in the horizontal (x, z) plane, spaced by the level's extent plus
GAP of it. Names get the suffix `_tI_J` so nodes stay distinguishable in reports. The tiles do
not touch; a leaking level's tiles can see each other through their openings, as the rooms of a
real level would.

Usage: make_tiled.py IN.glb OUT.glb COLS ROWS [--gap 0.1]
Prints the triangle count, the tile spacing and the bounds.
"""
import argparse
import copy
import json
import struct


def read_glb(path):
    data = open(path, 'rb').read()
    magic, version, length = struct.unpack_from('<III', data, 0)
    if magic != 0x46546C67 or version != 2:
        raise SystemExit(f'{path}: not a glTF 2.0 binary (.glb)')
    chunks, off = [], 12
    while off < length:
        size, kind = struct.unpack_from('<II', data, off)
        chunks.append((kind, data[off + 8:off + 8 + size]))
        off += 8 + size
    doc = json.loads(chunks[0][1])
    binary = next((c for k, c in chunks[1:] if k == 0x004E4942), b'')
    return doc, binary


def write_glb(path, doc, binary):
    text = json.dumps(doc, separators=(',', ':')).encode()
    text += b' ' * (-len(text) % 4)
    binary += b'\0' * (-len(binary) % 4)
    total = 12 + 8 + len(text) + (8 + len(binary) if binary else 0)
    with open(path + '.tmp', 'wb') as f:
        f.write(struct.pack('<III', 0x46546C67, 2, total))
        f.write(struct.pack('<II', len(text), 0x4E4F534A) + text)
        if binary:
            f.write(struct.pack('<II', len(binary), 0x004E4942) + binary)
    import os
    os.replace(path + '.tmp', path)


def bounds(doc):
    """World bounds from POSITION min/max (glTF requires them), node translations applied;
    rotations and scales are not (enough for spacing tiles)."""
    lo, hi = [1e300] * 3, [-1e300] * 3

    def walk(n, offset):
        node = doc['nodes'][n]
        t = node.get('translation', [0, 0, 0])
        o = [offset[k] + t[k] for k in range(3)]
        if 'mesh' in node:
            for prim in doc['meshes'][node['mesh']]['primitives']:
                acc = doc['accessors'][prim['attributes']['POSITION']]
                for k in range(3):
                    lo[k] = min(lo[k], acc['min'][k] + o[k])
                    hi[k] = max(hi[k], acc['max'][k] + o[k])
        for c in node.get('children', []):
            walk(c, o)

    for n in doc['scenes'][doc.get('scene', 0)]['nodes']:
        walk(n, [0, 0, 0])
    return lo, hi


def triangles(doc, roots):
    count = 0

    def walk(n):
        nonlocal count
        node = doc['nodes'][n]
        if 'mesh' in node:
            for prim in doc['meshes'][node['mesh']]['primitives']:
                if prim.get('mode', 4) != 4:
                    continue
                acc = prim.get('indices', prim['attributes']['POSITION'])
                count += doc['accessors'][acc]['count'] // 3
        for c in node.get('children', []):
            walk(c)

    for n in roots:
        walk(n)
    return count


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('input')
    ap.add_argument('output')
    ap.add_argument('cols', type=int)
    ap.add_argument('rows', type=int)
    ap.add_argument('--gap', type=float, default=0.1, help='space between tiles, of the extent')
    a = ap.parse_args()
    if a.cols < 1 or a.rows < 1:
        raise SystemExit('COLS and ROWS must be at least 1')
    doc, binary = read_glb(a.input)
    scene = doc['scenes'][doc.get('scene', 0)]
    roots = list(scene['nodes'])
    lo, hi = bounds(doc)
    step = [(hi[0] - lo[0]) * (1 + a.gap), (hi[2] - lo[2]) * (1 + a.gap)]
    original = doc['nodes']
    nodes, tiles = [], []

    def copy_node(n, suffix):
        node = copy.deepcopy(original[n])
        if 'name' in node:
            node['name'] += suffix
        kids = node.pop('children', [])
        index = len(nodes)
        nodes.append(node)
        if kids:
            node['children'] = [copy_node(c, suffix) for c in kids]
        return index

    for i in range(a.cols):
        for j in range(a.rows):
            suffix = f'_t{i}_{j}'
            children = [copy_node(r, suffix) for r in roots]
            nodes.append({'name': 'tile' + suffix, 'translation': [i * step[0], 0.0, j * step[1]],
                          'children': children})
            tiles.append(len(nodes) - 1)
    doc['nodes'] = nodes
    scene['nodes'] = tiles
    write_glb(a.output, doc, binary)
    print(f'{a.output}: {a.cols} x {a.rows} tiles, {triangles(doc, tiles)} triangles, '
          f'spacing {step[0]:.6g} x {step[1]:.6g}')


if __name__ == '__main__':
    main()
