// Surfaces: maximal connected sets of coplanar triangles of one node and one material, each
// with its plane and an orthonormal in-plane frame. The stage after loading; patches,
// lightmaps and the BSP all work per surface.
//
// Needs: a loaded Level. Gives: Surfaces, whose triangles are "surface triangles": a level
// triangle, or its reversed copy for the back of a doubleSided material.
#pragma once
#include <cstdint>
#include <vector>

#include <glm/glm.hpp>

#include "level/level.h"

namespace baker {

using SurfaceId = uint32_t;

struct SurfaceTriangle {
  TriangleId levelTriangle = 0;
  bool back = false;  // the reversed copy of a doubleSided triangle
};

struct Surface {
  NodeId node = 0;
  MaterialId material = 0;
  bool back = false;
  glm::dvec3 normal{0.0};  // unit, front side
  double offset = 0.0;     // plane: dot(normal, x) = offset
  // Frame: x = origin + u * axisU + v * axisV. The origin is the area centroid, so in-plane
  // coordinates stay small for levels far from the world origin. axisU follows the longest
  // boundary edge, so the frame (and the patch grid) turns with the geometry.
  glm::dvec3 origin{0.0}, axisU{0.0}, axisV{0.0};
  glm::dvec2 boundsMin{0.0}, boundsMax{0.0};  // of the triangles in (u, v)
  double area = 0.0;
  uint32_t firstTriangle = 0, triangleCount = 0;  // range in Surfaces::triangles

  glm::dvec2 toPlane(const glm::dvec3& p) const {
    const glm::dvec3 d = p - origin;
    return {glm::dot(d, axisU), glm::dot(d, axisV)};
  }
  glm::dvec3 fromPlane(const glm::dvec2& uv) const { return origin + uv.x * axisU + uv.y * axisV; }
};

struct SurfaceStats {
  uint64_t levelVertices = 0;   // triangle corners in
  uint64_t weldedVertices = 0;  // distinct vertices after welding
  uint64_t boundaryEdges = 0;   // edges with one triangle (open edges, T-junction edges)
  uint64_t nonManifoldFaces = 0;  // triangles refused by OpenMesh: on an edge with two others already
  double weldTolerance = 0.0, planeTolerance = 0.0, angleTolerance = 0.0;  // as used
  std::vector<glm::dvec3> openEdgeSamples;  // midpoints of the first 8 open edges (leaks)
};

struct Surfaces {
  std::vector<Surface> surfaces;
  std::vector<SurfaceTriangle> triangles;  // grouped by surface
  SurfaceStats stats;

  // Corner k of surface triangle i in world space, in counter-clockwise order from its front.
  glm::dvec3 corner(const Level& level, uint32_t i, int k) const {
    const SurfaceTriangle& t = triangles[i];
    const int kk = t.back ? (k == 0 ? 0 : 3 - k) : k;
    return level.cornerPosition[3 * t.levelTriangle + kk];
  }
  glm::dvec2 cornerUV(const Level& level, uint32_t i, int k, uint32_t set) const {
    const SurfaceTriangle& t = triangles[i];
    const int kk = t.back ? (k == 0 ? 0 : 3 - k) : k;
    return level.cornerUV[set][3 * t.levelTriangle + kk];
  }
};

// Welds vertices, then flood-fills coplanar, same-node, same-material triangles that share a
// vertex (which also joins a long edge to the short edges of a T-junction, whose chain ends at
// the long edge's corners). Tolerances come from numeric.h scaled by the level's size.
Surfaces buildSurfaces(const Level& level);

}  // namespace baker
