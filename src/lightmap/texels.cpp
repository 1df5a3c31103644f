// Texel lighting of one surface: coverage by exact clipping of its triangles against each texel,
// N x N sample points inside the surface, H = direct (light/light.h, per point) + indirect
// (PatchField), and B = E + rho H from the material at the texel (textures included).
#include <algorithm>
#include <cmath>

#include "common/numeric.h"
#include "common/polygon2.h"
#include "lightmap/steps.h"

namespace baker {
namespace {

bool insideConvex(const Polygon2& poly, glm::dvec2 q) {
  // Pieces come from clipping counter-clockwise triangles, but a surface frame may be mirrored;
  // inside means every edge has q on the same side (zero counts as inside: shared edges).
  int sign = 0;
  for (size_t i = 0, n = poly.size(); i < n; ++i) {
    const glm::dvec2 a = poly[i], b = poly[(i + 1) % n];
    const double c = (b.x - a.x) * (q.y - a.y) - (b.y - a.y) * (q.x - a.x);
    if (c > 0) {
      if (sign < 0) return false;
      sign = 1;
    } else if (c < 0) {
      if (sign > 0) return false;
      sign = -1;
    }
  }
  return true;
}

void computeCoverage(const Level& level, const Surfaces& surfaces, const Surface& s,
                     const SurfaceLightmap& m, int N, Coverage* c) {
  const size_t count = size_t(m.width) * m.height;
  c->area.assign(count, 0.0);
  c->mask.assign(count, 0);
  c->centroid.assign(count, glm::dvec2(0.0));
  c->bestPiece.assign(count, 0.0);
  c->triangle.assign(count, 0);
  const double ts = m.texelSize;
  Polygon2 poly, scratch, tri(3);
  for (uint32_t t = s.firstTriangle; t < s.firstTriangle + s.triangleCount; ++t) {
    for (int k = 0; k < 3; ++k) tri[k] = s.toPlane(surfaces.corner(level, t, k));
    const glm::dvec2 lo = glm::min(tri[0], glm::min(tri[1], tri[2])),
                     hi = glm::max(tri[0], glm::max(tri[1], tri[2]));
    const int i0 = std::clamp(int(std::floor((lo.x - m.origin.x) / ts)), 0, m.width - 1);
    const int i1 = std::clamp(int(std::floor((hi.x - m.origin.x) / ts)), 0, m.width - 1);
    const int j0 = std::clamp(int(std::floor((lo.y - m.origin.y) / ts)), 0, m.height - 1);
    const int j1 = std::clamp(int(std::floor((hi.y - m.origin.y) / ts)), 0, m.height - 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const glm::dvec2 a = m.origin + ts * glm::dvec2(i, j), b = a + glm::dvec2(ts);
        poly = tri;
        clipToRect(poly, a, b, scratch);
        if (poly.size() < 3) continue;
        const double area = std::abs(polygonArea(poly));
        if (!(area > eps::kClipAreaFloor * ts * ts)) continue;
        const size_t idx = size_t(j) * m.width + i;
        c->area[idx] += area;
        if (area > c->bestPiece[idx]) {
          c->bestPiece[idx] = area;
          c->centroid[idx] = polygonCentroid(poly, polygonArea(poly));
          c->triangle[idx] = t;
        }
        uint64_t bits = c->mask[idx];
        for (int q = 0; q < N * N; ++q) {
          if (bits & (uint64_t(1) << q)) continue;
          const glm::dvec2 p = a + ts * glm::dvec2((q % N + 0.5) / N, (q / N + 0.5) / N);
          if (insideConvex(poly, p)) bits |= uint64_t(1) << q;
        }
        c->mask[idx] = bits;
      }
  }
}

// Material value at a point of surface triangle t: factor times texture (glTF UVs by barycentrics).
glm::dvec3 materialAt(const Level& level, const Surfaces& surfaces, const Surface& s, uint32_t t,
                      glm::dvec2 q, const glm::dvec3& factor, const TextureRef& ref) {
  if (ref.texture == kInvalidId) return factor;
  const TriangleUVMap map = surfaces.uvMap(level, s, t, ref.texCoord);
  if (map.det == 0.0) return factor;
  return factor * sampleTexture(level.textures[ref.texture], map.at(q));
}

// The share of a texel its surface covers.
float coverageOf(double area, double texelSize) {
  return float(std::min(1.0, area / (texelSize * texelSize)));
}

}  // namespace

SurfaceTexelStats lightSurfaceTexels(const Level& level, const Surfaces& surfaces, SurfaceId sid,
                                     const LightSources& lights, const PatchField& field,
                                     const Occluder& occluder, const LightmapSettings& settings,
                                     double maxReflectance, TexelScratch& scratch, Lightmaps* out) {
  const Surface& s = surfaces.surfaces[sid];
  const SurfaceLightmap& m = out->surfaces[sid];
  const Material& mat = level.materials[s.material];
  const int N = settings.supersample;
  Coverage& c = scratch.coverage;
  computeCoverage(level, surfaces, s, m, N, &c);
  scratch.hidden.assign(size_t(m.width) * m.height, 0);
  selectForSurface(lights, sid, &scratch.receiver);
  ShadowRays rays{occluder, 2.0 * level.size() + 1.0};
  SurfaceTexelStats stats;
  std::vector<glm::dvec2>& pts = scratch.points;
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      const size_t idx = size_t(j) * m.width + i;
      if (!(c.area[idx] > 0.0)) continue;
      pts.clear();
      const glm::dvec2 a = m.origin + m.texelSize * glm::dvec2(i, j);
      for (int q = 0; q < N * N; ++q)
        if (c.mask[idx] & (uint64_t(1) << q))
          pts.push_back(a + m.texelSize * glm::dvec2((q % N + 0.5) / N, (q / N + 0.5) / N));
      if (pts.empty()) pts.push_back(c.centroid[idx]);  // a texel the surface only grazes
      // Sample points inside a solid (the floor under a block) are dropped: no light lands
      // there, and a renderer's bilinear filter reading such a texel beside the block's foot
      // would darken the visible floor next to it. A texel with nothing left is hidden and
      // filled from its visible neighbours by dilation (dilateSurface).
      std::erase_if(pts, [&](glm::dvec2 q) {
        return field.mayBeEnclosed(sid, q) && occluder.enclosed(s.fromPlane(q), s.normal);
      });
      if (pts.empty()) {
        scratch.hidden[idx] = 1;
        ++stats.hidden;
        out->coverage[m.firstTexel + idx] = coverageOf(c.area[idx], m.texelSize);
        continue;
      }
      glm::dvec3 H(0.0);
      for (const glm::dvec2& q : pts) {
        glm::dvec3 h = field.at(sid, q);
        addDirectIrradiance(lights, scratch.receiver, s.fromPlane(q), s.normal, rays, scratch.light,
                            &h);
        H += h;
      }
      H /= double(pts.size());
      stats.samples += pts.size();
      const glm::dvec2 centre = c.centroid[idx];
      glm::dvec3 rho = materialAt(level, surfaces, s, c.triangle[idx], centre, mat.reflectance,
                                  mat.reflectanceTexture);
      rho = glm::min(rho, glm::dvec3(maxReflectance));
      const glm::dvec3 E = materialAt(level, surfaces, s, c.triangle[idx], centre, mat.emission,
                                      mat.emissionTexture);
      const size_t t = m.firstTexel + idx;
      out->H[t] = glm::vec3(H);
      out->B[t] = glm::vec3(E + rho * H);
      out->coverage[t] = coverageOf(c.area[idx], m.texelSize);
    }
  stats.rays = rays.traced;
  return stats;
}

}  // namespace baker
