// Surfaces: maximal connected sets of coplanar triangles of one node and one material, each
// with its plane and an orthonormal in-plane frame. The stage after loading; patches,
// lightmaps and the BSP all work per surface.
//
// Needs: a loaded Level. Gives: Surfaces, whose triangles are "surface triangles": a level
// triangle, or its reversed copy for the back of a doubleSided material.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <vector>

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
  uint64_t nonManifoldFaces =
      0;  // triangles refused by OpenMesh: on an edge with two others already
  double weldTolerance = 0.0, planeTolerance = 0.0, angleTolerance = 0.0;  // as used
  std::vector<glm::dvec3> openEdgeSamples;  // midpoints of the first 8 open edges (leaks)
};

// The affine map from a surface triangle's plane coordinates (u, v) to one of its glTF UV sets,
// by barycentric coordinates; det is twice the triangle's signed area in the plane (0 when flat).
struct TriangleUVMap {
  glm::dvec2 p0{0.0}, uv0{0.0}, du1{0.0}, du2{0.0};
  glm::dvec2 e1{0.0}, e2{0.0};  // triangle edges from p0
  double det = 0.0;
  glm::dvec2 at(glm::dvec2 q) const {
    const glm::dvec2 d = q - p0;
    const double b1 = (d.x * e2.y - e2.x * d.y) / det, b2 = (e1.x * d.y - d.x * e1.y) / det;
    return uv0 + b1 * du1 + b2 * du2;
  }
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
  // True when point q (surface s's frame) lies in one of its triangles, edges included (and a
  // little beyond them: `slack` is edge length times distance outside).
  bool contains(const Level& level, SurfaceId s, glm::dvec2 q, double slack = 0.0) const {
    const Surface& f = surfaces[s];
    for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t) {
      glm::dvec2 p[3];
      for (int k = 0; k < 3; ++k) p[k] = f.toPlane(corner(level, t, k));
      auto side = [&](int a, int b) {
        const glm::dvec2 e = p[b] - p[a], d = q - p[a];
        return e.x * d.y - e.y * d.x;
      };
      if (side(0, 1) >= -slack && side(1, 2) >= -slack && side(2, 0) >= -slack) return true;
    }
    return false;
  }
  TriangleUVMap uvMap(const Level& level, const Surface& s, uint32_t i, uint32_t set) const {
    TriangleUVMap m;
    glm::dvec2 p[3], uv[3];
    for (int k = 0; k < 3; ++k) {
      p[k] = s.toPlane(corner(level, i, k));
      uv[k] = cornerUV(level, i, k, set);
    }
    m.p0 = p[0];
    m.e1 = p[1] - p[0];
    m.e2 = p[2] - p[0];
    m.det = m.e1.x * m.e2.y - m.e2.x * m.e1.y;
    m.uv0 = uv[0];
    m.du1 = uv[1] - uv[0];
    m.du2 = uv[2] - uv[0];
    return m;
  }
};

// Welds vertices, then flood-fills coplanar, same-node, same-material triangles that share a
// vertex (which also joins a long edge to the short edges of a T-junction, whose chain ends at
// the long edge's corners). Tolerances come from numeric.h scaled by the level's size.
Surfaces buildSurfaces(const Level& level);

}  // namespace baker
