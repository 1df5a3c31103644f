// Scenes shared by tests and benchmarks.
#pragma once
#include "ff_util.h"

namespace baker::test {

// A closed 10 x 10 x 3 room with a k x k grid of outward boxes standing on the floor: a
// "furnished room" whose patch count follows the patch size (0.6 -> ~1k, 0.14 -> ~20k).
inline GltfBuilder furnishedRoom(int k = 4) {
  GltfBuilder b;
  int wall = b.addMaterial({"wall", {0.7, 0.7, 0.7}});
  int lamp = b.addMaterial({"lamp", {0.8, 0.8, 0.8}, {1, 1, 1}, 20.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {10, 10, 3}, wall));
  b.addMesh(quadXY("lamp", {4.5f, 4.5f}, {5.5f, 5.5f}, 2.99f, true, lamp));
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const float x = 1.0f + 8.0f * i / k, y = 1.0f + 8.0f * j / k;
      MeshSpec box =
          roomBox("box", {x, y, 0}, {x + 1.0f, y + 0.8f, 0.5f + 0.3f * ((i + j) % 3)}, wall);
      for (size_t t = 0; t < box.indices.size(); t += 3)
        std::swap(box.indices[t + 1], box.indices[t + 2]);
      box.indices.erase(box.indices.begin(), box.indices.begin() + 6);
      box.name = "box_" + std::to_string(i) + "_" + std::to_string(j);
      b.addMesh(box);
    }
  return b;
}

}  // namespace baker::test
