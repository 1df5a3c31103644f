// Coplanar grouping. Vertices are welded on a hash grid (cell = weld tolerance, 27 neighbour
// cells searched), triangles are joined by breadth-first flood fill over a vertex -> triangle
// table (CSR). The fill compares each candidate with the seed triangle's plane, never with its
// neighbour's, so a slowly curving mesh cannot drift into one "planar" surface.
//
// OpenMesh is used to count open and non-manifold edges of each node's mesh (reported by
// `info`, and the first hint of a level that is not closed). The flood fill itself does not run
// over an OpenMesh halfedge structure because add_face refuses non-manifold faces ("complex
// edge"), which real levels have: every triangle must reach a surface.
#include "surface/surface.h"

// OpenMesh's property vectors trip GCC 12's -Wmaybe-uninitialized in their own templates.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <OpenMesh/Core/Mesh/PolyMesh_ArrayKernelT.hh>
#pragma GCC diagnostic pop
#include <algorithm>
#include <cmath>
#include <deque>
#include <iostream>
#include <unordered_map>

#include "common/check.h"
#include "common/numeric.h"

namespace baker {
namespace {

struct CellKey {
  int64_t x, y, z;
  bool operator==(const CellKey&) const = default;
};
// Teschner et al. 2003's spatial hash, in unsigned arithmetic: cell indices of a level far from
// the origin (1000 km at a 10 um weld tolerance is 1e11 cells) overflow a signed product.
struct CellHash {
  size_t operator()(const CellKey& k) const {
    return size_t(uint64_t(k.x) * 73856093u) ^ size_t(uint64_t(k.y) * 19349663u) ^
           size_t(uint64_t(k.z) * 83492791u);
  }
};

// Welds corner positions: returns, per corner, the id of its representative vertex.
std::vector<uint32_t> weld(const std::vector<glm::dvec3>& corners, double tol, uint64_t* count) {
  std::vector<uint32_t> ids(corners.size());
  std::vector<glm::dvec3> reps;
  std::unordered_map<CellKey, std::vector<uint32_t>, CellHash> grid;
  grid.reserve(corners.size());
  const double cell = std::max(tol, eps::kTinyPositive);
  // Clamped before the conversion, which is undefined past int64's range: cells clamped together
  // only share a bucket, which costs distance checks, not correctness.
  auto index = [&](double x) { return int64_t(std::clamp(std::floor(x / cell), -4.0e18, 4.0e18)); };
  auto keyOf = [&](const glm::dvec3& p) { return CellKey{index(p.x), index(p.y), index(p.z)}; };
  const double tol2 = tol * tol;
  for (size_t i = 0; i < corners.size(); ++i) {
    const glm::dvec3& p = corners[i];
    const CellKey k = keyOf(p);
    uint32_t found = kInvalidId;
    for (int dx = -1; dx <= 1 && found == kInvalidId; ++dx)
      for (int dy = -1; dy <= 1 && found == kInvalidId; ++dy)
        for (int dz = -1; dz <= 1 && found == kInvalidId; ++dz) {
          auto it = grid.find({k.x + dx, k.y + dy, k.z + dz});
          if (it == grid.end()) continue;
          for (uint32_t r : it->second) {
            const glm::dvec3 d = reps[r] - p;
            if (glm::dot(d, d) <= tol2) {
              found = r;
              break;
            }
          }
        }
    if (found == kInvalidId) {
      found = uint32_t(reps.size());
      reps.push_back(p);
      grid[k].push_back(found);
    }
    ids[i] = found;
  }
  *count = reps.size();
  return ids;
}

// Open and non-manifold edges of the whole level (closedness is a property of the level, not
// of a node), counted through OpenMesh: faces that OpenMesh refuses (complex edges) are the
// non-manifold ones; boundary edges of the rest are open edges.
void countEdges(const Level& level, const std::vector<uint32_t>& vertexOf, uint64_t vertexCount,
                SurfaceStats* stats) {
  using Mesh = OpenMesh::PolyMesh_ArrayKernelT<>;
  Mesh mesh;
  std::vector<Mesh::VertexHandle> handles(vertexCount);
  for (auto& h : handles) h = mesh.add_vertex(Mesh::Point(0, 0, 0));
  std::vector<glm::dvec3> position(vertexCount);
  for (size_t c = 0; c < vertexOf.size(); ++c) position[vertexOf[c]] = level.cornerPosition[c];
  std::vector<Mesh::VertexHandle> face(3);
  // add_face prints to std::cerr on complex edges; that is expected for real levels.
  std::streambuf* old = std::cerr.rdbuf(nullptr);
  for (TriangleId t = 0; t < level.triangleCount(); ++t) {
    for (int k = 0; k < 3; ++k) face[k] = handles[vertexOf[3 * t + k]];
    if (face[0] == face[1] || face[1] == face[2] || face[0] == face[2]) continue;  // welded flat
    if (!mesh.add_face(face).is_valid()) ++stats->nonManifoldFaces;
  }
  std::cerr.rdbuf(old);
  for (auto e : mesh.edges())
    if (mesh.is_boundary(e)) {
      ++stats->boundaryEdges;
      if (stats->openEdgeSamples.size() < 8) {
        const auto h = mesh.halfedge_handle(e, 0);
        const size_t a = size_t(mesh.from_vertex_handle(h).idx()),
                     b = size_t(mesh.to_vertex_handle(h).idx());
        stats->openEdgeSamples.push_back(0.5 * (position[a] + position[b]));
      }
    }
}

}  // namespace

Surfaces buildSurfaces(const Level& level) {
  Surfaces out;
  const double L = level.size();
  SurfaceStats& st = out.stats;
  st.weldTolerance = std::max(eps::kWeldRelative * L, eps::kWeldNoiseFactor * level.positionNoise);
  st.planeTolerance = std::max(eps::kCoplanarDistanceRelative * L, 10.0 * st.weldTolerance);
  st.angleTolerance = eps::kCoplanarAngle;
  st.levelVertices = level.cornerPosition.size();
  const std::vector<uint32_t> vertexOf =
      weld(level.cornerPosition, st.weldTolerance, &st.weldedVertices);
  countEdges(level, vertexOf, st.weldedVertices, &st);

  // Surface triangles: each level triangle, plus its reversed copy when doubleSided.
  std::vector<SurfaceTriangle> all;
  all.reserve(level.triangleCount());
  for (TriangleId t = 0; t < level.triangleCount(); ++t) {
    all.push_back({t, false});
    if (level.materials[level.triangleMaterial[t]].doubleSided) all.push_back({t, true});
  }
  Surfaces scratch;  // for corner() on `all`
  scratch.triangles = all;
  std::vector<glm::dvec3> normal(all.size());
  std::vector<double> area(all.size());
  for (size_t i = 0; i < all.size(); ++i) {
    const glm::dvec3 a = scratch.corner(level, uint32_t(i), 0),
                     b = scratch.corner(level, uint32_t(i), 1),
                     c = scratch.corner(level, uint32_t(i), 2);
    const glm::dvec3 n = glm::cross(b - a, c - a);
    area[i] = 0.5 * glm::length(n);
    normal[i] = n / (2.0 * area[i]);  // area > 0: the loader dropped degenerate triangles
  }

  // vertex -> surface-triangle table in CSR form.
  std::vector<uint32_t> vtOffsets(st.weldedVertices + 1, 0), vtList;
  for (const SurfaceTriangle& t : all)
    for (int k = 0; k < 3; ++k) ++vtOffsets[vertexOf[3 * t.levelTriangle + k] + 1];
  for (size_t v = 0; v < st.weldedVertices; ++v) vtOffsets[v + 1] += vtOffsets[v];
  vtList.resize(vtOffsets.back());
  {
    std::vector<uint32_t> fill(vtOffsets.begin(), vtOffsets.end() - 1);
    for (uint32_t i = 0; i < all.size(); ++i)
      for (int k = 0; k < 3; ++k) vtList[fill[vertexOf[3 * all[i].levelTriangle + k]]++] = i;
  }

  const double cosTol = std::cos(st.angleTolerance);
  std::vector<uint32_t> surfaceOf(all.size(), kInvalidId);
  std::deque<uint32_t> queue;
  std::vector<uint32_t> members;
  for (uint32_t seed = 0; seed < all.size(); ++seed) {
    if (surfaceOf[seed] != kInvalidId) continue;
    const SurfaceId sid = SurfaceId(out.surfaces.size());
    const TriangleId lt = all[seed].levelTriangle;
    const glm::dvec3 n0 = normal[seed];
    const double d0 = glm::dot(n0, scratch.corner(level, seed, 0));
    members.clear();
    queue.push_back(seed);
    surfaceOf[seed] = sid;
    while (!queue.empty()) {
      const uint32_t cur = queue.front();
      queue.pop_front();
      members.push_back(cur);
      for (int k = 0; k < 3; ++k) {
        const uint32_t v = vertexOf[3 * all[cur].levelTriangle + k];
        for (uint32_t j = vtOffsets[v]; j < vtOffsets[v + 1]; ++j) {
          const uint32_t cand = vtList[j];
          if (surfaceOf[cand] != kInvalidId) continue;
          const TriangleId ct = all[cand].levelTriangle;
          if (all[cand].back != all[seed].back ||
              level.triangleNode[ct] != level.triangleNode[lt] ||
              level.triangleMaterial[ct] != level.triangleMaterial[lt] ||
              glm::dot(normal[cand], n0) < cosTol)
            continue;
          bool onPlane = true;
          for (int q = 0; q < 3 && onPlane; ++q)
            onPlane =
                std::abs(glm::dot(n0, scratch.corner(level, cand, q)) - d0) <= st.planeTolerance;
          if (!onPlane) continue;
          surfaceOf[cand] = sid;
          queue.push_back(cand);
        }
      }
    }
    std::sort(members.begin(), members.end());  // deterministic order: input order

    Surface s;
    s.node = level.triangleNode[lt];
    s.material = level.triangleMaterial[lt];
    s.back = all[seed].back;
    s.firstTriangle = uint32_t(out.triangles.size());
    s.triangleCount = uint32_t(members.size());
    glm::dvec3 nsum(0.0), csum(0.0);
    for (uint32_t m : members) {
      out.triangles.push_back(all[m]);
      nsum += area[m] * normal[m];
      const glm::dvec3 cen = (scratch.corner(level, m, 0) + scratch.corner(level, m, 1) +
                              scratch.corner(level, m, 2)) /
                             3.0;
      csum += area[m] * cen;
      s.area += area[m];
    }
    s.normal = glm::normalize(nsum);
    s.origin = csum / s.area;
    s.offset = glm::dot(s.normal, s.origin);

    // axisU along the longest boundary edge (an edge used once within the surface), ties
    // resolved by input order so that a rotated copy of a level gets the same frame.
    std::unordered_map<uint64_t, int> edgeUse;
    auto edgeKey = [&](uint32_t a, uint32_t b) {
      return a < b ? (uint64_t(a) << 32 | b) : (uint64_t(b) << 32 | a);
    };
    for (uint32_t m : members)
      for (int k = 0; k < 3; ++k)
        ++edgeUse[edgeKey(vertexOf[3 * all[m].levelTriangle + k],
                          vertexOf[3 * all[m].levelTriangle + (k + 1) % 3])];
    glm::dvec3 bestDir(0.0);
    double bestLen = 0.0;
    for (int pass = 0; pass < 2 && bestLen == 0.0; ++pass)
      for (uint32_t m : members)
        for (int k = 0; k < 3; ++k) {
          const uint32_t a = vertexOf[3 * all[m].levelTriangle + k],
                         b = vertexOf[3 * all[m].levelTriangle + (k + 1) % 3];
          if (pass == 0 && edgeUse[edgeKey(a, b)] != 1) continue;
          glm::dvec3 e = scratch.corner(level, m, (k + 1) % 3) - scratch.corner(level, m, k);
          e -= glm::dot(e, s.normal) * s.normal;
          const double len = glm::length(e);
          if (len > bestLen * (1.0 + eps::kLongestEdgeTie)) {
            bestLen = len;
            bestDir = e / len;
          }
        }
    s.axisU = bestDir;
    s.axisV = glm::cross(s.normal, s.axisU);
    s.boundsMin = glm::dvec2(std::numeric_limits<double>::infinity());
    s.boundsMax = -s.boundsMin;
    for (uint32_t i = s.firstTriangle; i < s.firstTriangle + s.triangleCount; ++i)
      for (int k = 0; k < 3; ++k) {
        const glm::dvec2 p = s.toPlane(out.corner(level, i, k));
        s.boundsMin = glm::min(s.boundsMin, p);
        s.boundsMax = glm::max(s.boundsMax, p);
      }
    out.surfaces.push_back(s);
  }
  BAKER_CHECK_EQ(out.triangles.size(), all.size());
  return out;
}

}  // namespace baker
