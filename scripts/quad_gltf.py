"""Writing a glTF of quad meshes, for the level scripts (make_rooms.py, make_blocks.py): one
embedded buffer, float positions and uint32 indices per mesh, one node per mesh."""
import base64
import json
import os
import struct


class QuadGltf:
    def __init__(self, generator, materials, extensions_used):
        self.blob = bytearray()
        self.gltf = {"asset": {"version": "2.0", "generator": generator},
                     "extensionsUsed": extensions_used,
                     "scenes": [{"nodes": []}], "scene": 0, "nodes": [], "meshes": [], "accessors": [],
                     "bufferViews": [], "materials": materials}

    def add_node(self, node):
        self.gltf["nodes"].append(node)
        self.gltf["scenes"][0]["nodes"].append(len(self.gltf["nodes"]) - 1)

    def add_mesh(self, name, quads, material):
        """Quads (4 corners, counter-clockwise from the front) as two triangles each."""
        gltf, blob = self.gltf, self.blob
        positions, indices = [], []
        for q in quads:
            base = len(positions)
            positions.extend(q)
            indices.extend([base, base + 1, base + 2, base, base + 2, base + 3])
        lo = [min(p[i] for p in positions) for i in range(3)]
        hi = [max(p[i] for p in positions) for i in range(3)]
        pos_off = len(blob)
        for p in positions:
            blob.extend(struct.pack("<3f", *p))
        idx_off = len(blob)
        for i in indices:
            blob.extend(struct.pack("<I", i))
        v = len(gltf["bufferViews"])
        gltf["bufferViews"].append({"buffer": 0, "byteOffset": pos_off, "byteLength": idx_off - pos_off, "target": 34962})
        gltf["bufferViews"].append({"buffer": 0, "byteOffset": idx_off, "byteLength": len(blob) - idx_off, "target": 34963})
        a = len(gltf["accessors"])
        gltf["accessors"].append({"bufferView": v, "componentType": 5126, "count": len(positions), "type": "VEC3", "min": lo, "max": hi})
        gltf["accessors"].append({"bufferView": v + 1, "componentType": 5125, "count": len(indices), "type": "SCALAR"})
        gltf["meshes"].append({"name": name, "primitives": [{"attributes": {"POSITION": a}, "indices": a + 1, "material": material}]})
        self.add_node({"name": name, "mesh": len(gltf["meshes"]) - 1})

    def write(self, path):
        while len(self.blob) % 4:
            self.blob.append(0)
        self.gltf["buffers"] = [{"byteLength": len(self.blob), "uri": "data:application/octet-stream;base64," + base64.b64encode(bytes(self.blob)).decode()}]
        os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
        with open(path, "w") as f:
            json.dump(self.gltf, f, indent=1)
            f.write("\n")
