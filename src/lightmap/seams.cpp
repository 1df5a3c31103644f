// Seams: how much the lightmap jumps across an edge two surfaces share (issue 12: "texels on
// either side of an edge shared by two surfaces must agree within their own error").
//
// Which edges: boundary edges of one surface whose two ends are the ends of a boundary edge of
// another (after welding at the level's weld tolerance), where the two surfaces' normals differ
// by less than kSmoothEdgeDegrees: one wall cut in two because its corners are not quite
// coplanar (the Cornell box's left wall), a floor of two materials. Across a crease of a few
// degrees the true irradiance is continuous to within the crease's cosine, so a jump there is
// the bake's; across a room's 90-degree corner H really differs and is not a seam. Edges that
// meet another surface's edge only in part (T-junctions) are not found.
#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "lightmap/lightmap.h"

namespace baker {
namespace {

using Key = std::tuple<int64_t, int64_t, int64_t>;

Key snap(const glm::dvec3& x, double cell) {
  return {int64_t(std::llround(x.x / cell)), int64_t(std::llround(x.y / cell)),
          int64_t(std::llround(x.z / cell))};
}

}  // namespace

std::vector<SmoothEdge> smoothSharedEdges(const Level& level, const Surfaces& surfaces,
                                          double maxDegrees) {
  // Snapping to 4 weld tolerances: corners the welder joined land on one key unless they lie
  // on a cell boundary, which only loses an edge from the count (a measurement, not a weld).
  const double cell = std::max(4.0 * surfaces.stats.weldTolerance, 1e-12);
  struct End {
    SurfaceId surface;
    glm::dvec3 a, b;
  };
  std::map<std::pair<Key, Key>, std::vector<End>> edges;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    const Surface& f = surfaces.surfaces[s];
    std::map<std::pair<Key, Key>, std::pair<int, End>> own;  // edge -> (uses, ends)
    for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t)
      for (int k = 0; k < 3; ++k) {
        const glm::dvec3 a = surfaces.corner(level, t, k),
                         b = surfaces.corner(level, t, (k + 1) % 3);
        Key ka = snap(a, cell), kb = snap(b, cell);
        if (ka == kb) continue;
        if (kb < ka) std::swap(ka, kb);
        auto [it, fresh] = own.try_emplace({ka, kb}, 0, End{s, a, b});
        ++it->second.first;
      }
    for (const auto& [key, use] : own)
      if (use.first == 1) edges[key].push_back(use.second);  // on this surface's boundary
  }
  const double cosLimit = std::cos(maxDegrees * M_PI / 180.0);
  std::vector<SmoothEdge> out;
  for (const auto& [key, ends] : edges)
    for (size_t i = 0; i < ends.size(); ++i)
      for (size_t j = i + 1; j < ends.size(); ++j) {
        const Surface& A = surfaces.surfaces[ends[i].surface];
        const Surface& B = surfaces.surfaces[ends[j].surface];
        if (glm::dot(A.normal, B.normal) < cosLimit) continue;
        out.push_back({ends[i].surface, ends[j].surface, ends[i].a, ends[i].b});
      }
  return out;
}

std::vector<SmoothEdge> unseparatedEdges(const Surfaces& surfaces, const Occluder& occluder,
                                         const std::vector<SmoothEdge>& edges, double texelSize,
                                         uint64_t* separated) {
  // A wall standing on the edge (two rooms' floors meeting under a partition) makes the light
  // really jump there, so such an edge is neither blended nor measured. Test: at the edge's
  // quarter points, a segment from half a texel inside one surface to half a texel inside the
  // other, an eighth of a texel above both (above a 10-degree ridge the chord dips by under
  // 0.045 texels): blocked anywhere means separated.
  std::vector<SmoothEdge> out;
  *separated = 0;
  const double d = 0.5 * texelSize, h = 0.125 * texelSize;
  for (const SmoothEdge& e : edges) {
    const Surface& A = surfaces.surfaces[e.a];
    const Surface& B = surfaces.surfaces[e.b];
    const glm::dvec3 dir = glm::normalize(e.to - e.from), mid = 0.5 * (e.from + e.to);
    auto inward = [&](const Surface& f) {  // in f's plane, across the edge towards f's centroid
      glm::dvec3 v = glm::cross(f.normal, dir);
      return glm::dot(v, f.origin - mid) < 0.0 ? -v : v;
    };
    const glm::dvec3 inA = inward(A), inB = inward(B);
    bool blocked = false;
    for (double t : {0.25, 0.5, 0.75}) {
      const glm::dvec3 x = e.from + t * (e.to - e.from);
      blocked =
          blocked || occluder.occluded(x + d * inA + h * A.normal, x + d * inB + h * B.normal);
    }
    if (blocked)
      ++*separated;
    else
      out.push_back(e);
  }
  return out;
}

glm::dvec3 sampleSurfaceH(const Lightmaps& maps, const Surface& f, SurfaceId s,
                          const glm::dvec3& x) {
  // As a renderer's bilinear filter reads the atlas: texel centres at (i + 1/2) texels from the
  // origin, clamped to the surface's texels (padding included: dilation filled it).
  const SurfaceLightmap& m = maps.surfaces[s];
  const glm::dvec2 g = (f.toPlane(x) - m.origin) / m.texelSize - 0.5;
  const double gx = std::clamp(g.x, 0.0, double(m.width - 1));
  const double gy = std::clamp(g.y, 0.0, double(m.height - 1));
  const int i = std::min(int(gx), std::max(0, m.width - 2));
  const int j = std::min(int(gy), std::max(0, m.height - 2));
  const double tx = gx - i, ty = gy - j;
  auto at = [&](int a, int b) {
    a = std::min(a, m.width - 1);
    b = std::min(b, m.height - 1);
    return glm::dvec3(maps.H[m.firstTexel + size_t(b) * m.width + a]);
  };
  return (1 - tx) * (1 - ty) * at(i, j) + tx * (1 - ty) * at(i + 1, j) +
         (1 - tx) * ty * at(i, j + 1) + tx * ty * at(i + 1, j + 1);
}

SeamStats measureSeams(const Surfaces& surfaces, const Lightmaps& maps,
                       const std::vector<SmoothEdge>& edges) {
  SeamStats st;
  st.edges = edges.size();
  // The floor under which a difference is not relative: 1% of the mean covered texel's H, so a
  // black corner's rounding does not read as a 100% jump.
  glm::dvec3 sum(0.0);
  uint64_t n = 0;
  for (size_t t = 0; t < maps.H.size(); ++t)
    if (maps.coverage[t] > 0.0f) sum += glm::dvec3(maps.H[t]), ++n;
  const glm::dvec3 mean = n ? sum / double(n) : glm::dvec3(0.0);
  const double floor = std::max(1e-300, 0.01 * std::max({mean.x, mean.y, mean.z}));
  std::vector<double> jumps;
  for (const SmoothEdge& e : edges) {
    const Surface& A = surfaces.surfaces[e.a];
    const Surface& B = surfaces.surfaces[e.b];
    const double len = glm::length(e.to - e.from);
    const double texel = std::min(maps.surfaces[e.a].texelSize, maps.surfaces[e.b].texelSize);
    const int k = std::max(3, int(std::ceil(len / texel)));
    for (int q = 0; q < k; ++q) {
      const glm::dvec3 x = e.from + ((q + 0.5) / k) * (e.to - e.from);
      const glm::dvec3 ha = sampleSurfaceH(maps, A, e.a, x), hb = sampleSurfaceH(maps, B, e.b, x);
      double jump = 0.0;
      for (int c = 0; c < 3; ++c)
        jump = std::max(jump, std::abs(ha[c] - hb[c]) / std::max(0.5 * (ha[c] + hb[c]), floor));
      jumps.push_back(jump);
      if (jump > st.maxJump) {
        st.maxJump = jump;
        st.worst = e;
        st.worstPoint = x;
      }
    }
  }
  st.points = jumps.size();
  if (!jumps.empty()) {
    std::sort(jumps.begin(), jumps.end());
    st.medianJump = jumps[jumps.size() / 2];
    st.p95Jump = jumps[std::min(jumps.size() - 1, size_t(0.95 * double(jumps.size())))];
  }
  return st;
}

}  // namespace baker
