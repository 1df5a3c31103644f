// Texel lighting of one surface, in two halves: coverage by exact clipping of its triangles
// against each texel, N x N sample points inside the surface and their direct light (light/
// light.h, per point) before the solve; after it, H = that + indirect (PatchField) and B = E +
// rho H from the material at the texel (textures included).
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

// The sample points of texel idx: its covered sub-samples (`bits` of them, N x N per texel), or
// the centroid of its largest piece when it has none (a texel the surface only grazes).
void texelPoints(const SurfaceLightmap& m, const Coverage& c, size_t idx, uint64_t bits, int N,
                 std::vector<glm::dvec2>* pts, std::vector<int>* bit) {
  pts->clear();
  bit->clear();
  const glm::dvec2 a =
      m.origin + m.texelSize * glm::dvec2(double(idx % size_t(m.width)), double(idx / m.width));
  for (int q = 0; q < N * N; ++q)
    if (bits & (uint64_t(1) << q)) {
      pts->push_back(a + m.texelSize * glm::dvec2((q % N + 0.5) / N, (q / N + 0.5) / N));
      bit->push_back(q);
    }
  if (pts->empty()) {
    pts->push_back(c.centroid[idx]);
    bit->push_back(-1);
  }
}

}  // namespace

SurfaceTexelStats lightSurfaceDirect(const Level& level, const Surfaces& surfaces, SurfaceId sid,
                                     const LightSources& lights, const Patches& P,
                                     const std::vector<double>& exposedShare,
                                     const Occluder& occluder, const LightmapSettings& settings,
                                     TexelScratch& scratch, TexelDirect* out,
                                     std::vector<PatchPoints>* patchPoints) {
  const Surface& s = surfaces.surfaces[sid];
  const SurfaceLightmap& m = out->maps.surfaces[sid];
  const int N = settings.supersample;
  Coverage& c = scratch.coverage;
  computeCoverage(level, surfaces, s, m, N, &c);
  selectForSurface(lights, sid, &scratch.receiver);
  ShadowRays rays{occluder, 2.0 * level.size() + 1.0};
  SurfaceTexelStats stats;
  const double pointArea = m.texelSize * m.texelSize / double(N * N);
  for (size_t idx = 0; idx < size_t(m.width) * m.height; ++idx) {
    if (!(c.area[idx] > 0.0)) continue;
    const size_t t = m.firstTexel + idx;
    out->maps.coverage[t] = coverageOf(c.area[idx], m.texelSize);
    texelPoints(m, c, idx, c.mask[idx], N, &scratch.points, &scratch.bits);
    const double w = scratch.bits[0] < 0 ? c.area[idx] : pointArea;
    glm::dvec3 sum(0.0);
    uint64_t kept = 0;
    int lit = 0;
    for (size_t k = 0; k < scratch.points.size(); ++k) {
      const glm::dvec2 q = scratch.points[k];
      const glm::dvec3 x = s.fromPlane(q);
      const PatchId p = patchAtPoint(surfaces, P, sid, q);
      const glm::dvec2 d = p == kInvalidPatch ? glm::dvec2(0.0) : q - s.toPlane(P.centroid[p]);
      // Sample points inside a solid (the floor under a block) are dropped: no light lands
      // there, and a renderer's bilinear filter reading such a texel beside the block's foot
      // would darken the visible floor next to it. A texel with nothing left is hidden and
      // filled from its visible neighbours by dilation (dilateSurface). For the patch they count
      // with no light (PatchPoints): tracing their rays gave pandora's and the Cornell box's
      // patches exactly the same light, since the solid's own faces block them.
      if (p != kInvalidPatch && !exposedShare.empty() && exposedShare[p] < 1.0 &&
          occluder.enclosed(x, s.normal)) {
        (*patchPoints)[p].add(d, w, glm::dvec3(0.0), glm::dvec3(0.0));
        continue;
      }
      glm::dvec3 carried(0.0), other(0.0);
      addDirectIrradiance(lights, scratch.receiver, x, s.normal, rays, scratch.light, &carried,
                          &other);
      if (p != kInvalidPatch) (*patchPoints)[p].add(d, w, carried, other);
      sum += carried + other;
      if (scratch.bits[k] >= 0) kept |= uint64_t(1) << scratch.bits[k];
      ++lit;
    }
    if (lit == 0) {
      out->hidden[t] = 1;
      ++stats.hidden;
      continue;
    }
    out->kept[t] = kept;
    out->direct[t] = sum / double(lit);
    stats.samples += uint64_t(lit);
  }
  stats.rays = rays.traced;
  return stats;
}

void finishSurfaceTexels(const Level& level, const Surfaces& surfaces, SurfaceId sid,
                         const PatchField& field, const LightmapSettings& settings,
                         double maxReflectance, const TexelDirect& direct, TexelScratch& scratch,
                         Lightmaps* out, std::vector<glm::vec3>* rhoOut) {
  const Surface& s = surfaces.surfaces[sid];
  const SurfaceLightmap& m = out->surfaces[sid];
  const Material& mat = level.materials[s.material];
  const int N = settings.supersample;
  Coverage& c = scratch.coverage;
  // The coverage again rather than kept from step 2: its centroids and triangles would hold
  // 20 bytes per texel through the solve, and clipping costs 0.8% of pandora's bake.
  computeCoverage(level, surfaces, s, m, N, &c);
  for (size_t idx = 0; idx < size_t(m.width) * m.height; ++idx) {
    const size_t t = m.firstTexel + idx;
    if (!(c.area[idx] > 0.0) || direct.hidden[t]) continue;
    texelPoints(m, c, idx, direct.kept[t], N, &scratch.points, &scratch.bits);
    glm::dvec3 indirect(0.0);
    for (const glm::dvec2& q : scratch.points) indirect += field.at(sid, q);
    const glm::dvec3 H = indirect / double(scratch.points.size()) + direct.direct[t];
    const glm::dvec2 centre = c.centroid[idx];
    glm::dvec3 rho = materialAt(level, surfaces, s, c.triangle[idx], centre, mat.reflectance,
                                mat.reflectanceTexture);
    rho = glm::min(rho, glm::dvec3(maxReflectance));
    const glm::dvec3 E =
        materialAt(level, surfaces, s, c.triangle[idx], centre, mat.emission, mat.emissionTexture);
    out->H[t] = glm::vec3(H);
    out->B[t] = glm::vec3(E + rho * H);
    (*rhoOut)[t] = glm::vec3(rho);
  }
}

}  // namespace baker
