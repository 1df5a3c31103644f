// Lightmap texels: layout per surface, coverage by exact clipping, direct light per sample point,
// indirect light interpolated from the patch solution, dilation, and atlas packing.
//
// Direct light from an emitting patch j at a point x with normal n is E_j F(x -> j) V, with F
// Lambert's contour integral over j's pieces (Baum, Rushmeier & Winget 1989, eq. 2, in
// hemicube.h) and V the share of visibility points on j that x sees: the same estimator as the
// ray-cast form factors, so soft shadows come out of several points per emitter. Punctual
// lights: I cos(theta) / r^2 with one shadow ray (solver/punctual.h).
// Indirect light: H - Hdirect per patch (the solver's light from everything but the texel
// emitters' first bounce), averaged onto the vertices of the patch grid and interpolated
// bilinearly, the classic radiosity display step (Cohen & Wallace 1993, sec. 9.2: "vertex
// radiosities by averaging the adjacent elements").
// Atlas: skyline rectangle packing from Debian's stb_rect_pack.
#include "lightmap/lightmap.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#define STB_RECT_PACK_IMPLEMENTATION
#include <stb/stb_rect_pack.h>

#include "common/check.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/polygon2.h"
#include "hemicube/hemicube.h"
#include "solver/punctual.h"

namespace baker {
namespace {

// Atlas pages are at most this many texels on a side (a common GPU texture limit).
constexpr int kMaxAtlasSize = 4096;
constexpr int kMinAtlasSize = 64;

double roundTwoDigits(double x) {
  if (!(x > 0.0)) return 1.0;
  const double mag = std::pow(10.0, std::floor(std::log10(x)) - 1.0);
  return std::round(x / mag) * mag;
}

double sum3(const glm::dvec3& v) { return v.x + v.y + v.z; }

// An emitting patch lit per texel, with two sets of visibility points: a coarse k x k grid,
// and a fine 2k x 2k one used only where the coarse set is split (the penumbra), so shadows
// get fine gradations for the price of the coarse set almost everywhere.
struct TexelEmitter {
  PatchId patch;
  uint32_t firstPoint, pointCount;  // coarse points, into the visibility points
  uint32_t firstFine, fineCount;    // fine points
};

// One sample point per covered sub-texel (or the inside part's centroid), in the surface frame.
struct Coverage {
  std::vector<double> area;          // covered area per texel
  std::vector<uint64_t> mask;        // covered sub-samples (N x N <= 64)
  std::vector<glm::dvec2> centroid;  // of the largest covered piece
  std::vector<double> bestPiece;     // its area
  std::vector<uint32_t> triangle;    // the surface triangle of that piece (texture lookups)
};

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

// Can emitting patch j light any point of surface s? Some vertex of j in front of s's plane,
// and some corner of s in front of j. Conservative (visibility is left to the rays).
bool canLight(const Level& level, const Surfaces& surfaces, const Patches& P, SurfaceId sid,
              PatchId j) {
  const Surface& s = surfaces.surfaces[sid];
  if (P.surface[j] == sid) return false;
  bool front = false;
  for (uint32_t v = P.vertexOffsets[P.pieceOffsets[j]];
       v < P.vertexOffsets[P.pieceOffsets[j + 1]] && !front; ++v)
    front = glm::dot(s.normal, P.vertices[v]) - s.offset > 0.0;
  if (!front) return false;
  for (uint32_t t = s.firstTriangle; t < s.firstTriangle + s.triangleCount; ++t)
    for (int k = 0; k < 3; ++k)
      if (glm::dot(P.normal[j], surfaces.corner(level, t, k) - P.centroid[j]) > 0.0) return true;
  return false;
}

int emitterGrid(const Patches& P, SurfaceId s, int emitterPoints) {
  const uint32_t n = P.surfacePatchOffsets[s + 1] - P.surfacePatchOffsets[s];
  return std::max(1, int(std::lround(std::sqrt(double(emitterPoints) / std::max(1u, n)))));
}

}  // namespace

double defaultTexelSize(const Surfaces& surfaces, double texelsPerLevel) {
  double total = 0.0;
  for (const Surface& s : surfaces.surfaces) total += s.area;
  return roundTwoDigits(std::sqrt(total / texelsPerLevel));
}

LightmapSplit chooseLightmapSplit(const Level& level, const Surfaces& surfaces, const Patches& P,
                                  const LightmapSettings& settings) {
  LightmapSplit split;
  split.texelEmitter.assign(P.size(), 0);
  struct Emitter {
    SurfaceId surface;
    double flux, cost;
  };
  double totalArea = 0.0;
  for (const Surface& f : surfaces.surfaces) totalArea += f.area;
  std::vector<Emitter> emitters;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    double flux = 0.0, perTexel = 0.0;
    const int k = emitterGrid(P, s, settings.emitterPoints);
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p) {
      flux += P.area[p] * sum3(P.emission[p]);
      perTexel +=
          k * k + (P.vertexOffsets[P.pieceOffsets[p + 1]] - P.vertexOffsets[P.pieceOffsets[p]]);
    }
    if (!(flux > 0.0)) continue;
    // Only texels of surfaces it can light pay for an emitter: its cost is weighted by their
    // share of the level's area (its first patch stands for the surface's orientation).
    double reach = 0.0;
    for (SurfaceId r = 0; r < surfaces.surfaces.size(); ++r)
      if (canLight(level, surfaces, P, r, P.surfacePatchOffsets[s]))
        reach += surfaces.surfaces[r].area;
    emitters.push_back({s, flux, perTexel * reach / std::max(totalArea, 1e-300)});
  }
  std::sort(emitters.begin(), emitters.end(), [](const Emitter& a, const Emitter& b) {
    return a.flux > b.flux || (a.flux == b.flux && a.surface < b.surface);
  });
  double cost = 0.0, fluxIn = 0.0, fluxAll = 0.0;
  for (const Emitter& e : emitters) {
    fluxAll += e.flux;
    if (cost + e.cost > settings.texelEmitterBudget) {
      ++split.patchEmitterSurfaces;
      continue;
    }
    cost += e.cost;
    fluxIn += e.flux;
    ++split.texelEmitterSurfaces;
    for (PatchId p = P.surfacePatchOffsets[e.surface]; p < P.surfacePatchOffsets[e.surface + 1];
         ++p)
      split.texelEmitter[p] = P.emission[p] != glm::dvec3(0.0);
  }
  if (emitters.empty())
    split.reason = "no emitting surfaces";
  else if (split.texelEmitterSurfaces == 0)
    split.reason = fmt::format(
        "no emitting surface fits the budget of {:.0f} rays and edges per texel on average, so all "
        "{} "
        "stay in the patch solution (large emitters give smooth light; --simulate-all lights them "
        "per texel)",
        settings.texelEmitterBudget, split.patchEmitterSurfaces);
  else if (split.patchEmitterSurfaces == 0)
    split.reason = fmt::format(
        "all {} emitting surfaces are lit per texel (cost {:.0f} of {:.0f} rays and edges per "
        "texel on average)",
        split.texelEmitterSurfaces, cost, settings.texelEmitterBudget);
  else
    split.reason = fmt::format(
        "the {} brightest emitting surfaces ({:.1f}% of the emitted flux) are lit per texel; the "
        "other {} stay in the "
        "patch solution (budget {:.0f} rays and edges per texel on average)",
        split.texelEmitterSurfaces, 100.0 * fluxIn / fluxAll, split.patchEmitterSurfaces,
        settings.texelEmitterBudget);
  return split;
}

Lightmaps bakeLightmaps(const Level& level, const Surfaces& surfaces, const Patches& P,
                        const Radiosity& r, const Occluder& occluder, const LightmapSplit& split,
                        const LightmapSettings& settings, const ProgressFn& progress) {
  if (settings.supersample < 1 || settings.supersample > 8)
    throw UsageError(fmt::format("--supersample {} is outside 1..8", settings.supersample));
  BAKER_CHECK_EQ(r.Hdirect.size(), P.size());
  BAKER_CHECK_EQ(P.gridSize.size(), surfaces.surfaces.size());
  Lightmaps out;
  out.texelSize = settings.texelSize > 0.0 ? settings.texelSize
                                           : defaultTexelSize(surfaces, settings.texelsPerLevel);
  const int pad = std::max(0, settings.padding), N = settings.supersample;

  // Layout, refusing absurd sizes before allocating (exit 4, like the patch grid).
  double texels = 0.0;
  uint32_t capped = 0;
  out.surfaces.resize(surfaces.surfaces.size());
  for (SurfaceId sid = 0; sid < surfaces.surfaces.size(); ++sid) {
    const Surface& s = surfaces.surfaces[sid];
    SurfaceLightmap& m = out.surfaces[sid];
    const glm::dvec2 ext = s.boundsMax - s.boundsMin;
    m.texelSize = out.texelSize;
    if (std::max(ext.x, ext.y) / m.texelSize > settings.maxSize) {
      m.texelSize = std::max(ext.x, ext.y) / settings.maxSize;
      if (capped++ < 8)
        out.warnings.push_back(fmt::format(
            "node '{}': a surface {:.4g} x {:.4g} units needs more than --max-lightmap-size "
            "{} texels at texel size {:.4g}; its texels are {:.4g} instead",
            level.nodes[s.node].name, ext.x, ext.y, settings.maxSize, out.texelSize, m.texelSize));
    }
    const int nu = std::max(1, int(std::ceil(ext.x / m.texelSize - eps::kGridCountSlack)));
    const int nv = std::max(1, int(std::ceil(ext.y / m.texelSize - eps::kGridCountSlack)));
    m.width = nu + 2 * pad;
    m.height = nv + 2 * pad;
    m.origin = s.boundsMin - double(pad) * m.texelSize;
    texels += double(m.width) * m.height;
  }
  if (capped > 8)
    out.warnings.push_back(
        fmt::format("{} more surfaces had their texels enlarged the same way", capped - 8));
  if (!(texels <= 2e8))
    throw ComputeError(
        level.path,
        fmt::format("texel size {} would need {:.3g} lightmap texels (the limit is 2e8); use a "
                    "larger --texel-size",
                    out.texelSize, texels));
  uint64_t next = 0;
  for (SurfaceLightmap& m : out.surfaces) {
    m.firstTexel = next;
    next += uint64_t(m.width) * m.height;
  }
  out.H.assign(next, glm::vec3(0.0f));
  out.B.assign(next, glm::vec3(0.0f));
  out.coverage.assign(next, 0.0f);

  // Texel emitters and their visibility points (k x k per patch, about emitterPoints per surface).
  std::vector<TexelEmitter> emitters;
  std::vector<SubSample> points, scratch;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    const int k = emitterGrid(P, s, settings.emitterPoints);
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p) {
      if (split.texelEmitter.empty() || !split.texelEmitter[p]) continue;
      TexelEmitter e{p, uint32_t(points.size()), 0, 0, 0};
      patchSubSamples(P, p, k, &scratch);
      e.pointCount = uint32_t(scratch.size());
      points.insert(points.end(), scratch.begin(), scratch.end());
      patchSubSamples(P, p, 2 * k, &scratch);
      e.firstFine = uint32_t(points.size());
      e.fineCount = uint32_t(scratch.size());
      points.insert(points.end(), scratch.begin(), scratch.end());
      emitters.push_back(e);
    }
  }
  // Outline points per texel-emitter surface: its corners, pulled 1e-3 of the way to its
  // centre so they lie on it. They only *detect* a penumbra (the first occluded point as a
  // blocker's shadow reaches an emitter is on its outline, which patch centroids miss by half a
  // patch, leaving a jagged edge where the coarse set switched to the fine one too late).
  std::vector<uint32_t> outlineOffset(surfaces.surfaces.size() + 1, 0);
  std::vector<glm::dvec3> outline;
  std::vector<double> outlineRadius(surfaces.surfaces.size(),
                                    0.0);  // largest corner distance from the origin
  // Uniform texel emitters (one emission over the whole surface) and their triangles: where every
  // coarse point agrees, the sum of the patches' form factors is the surface's, computed from its
  // few triangles instead of all its patches (7 x 7 patches on a lamp: 2 integrals, not 49).
  std::vector<uint8_t> uniformEmitter(surfaces.surfaces.size(), 0);
  std::vector<uint32_t> emitterTriOffset(surfaces.surfaces.size() + 1, 0);
  std::vector<glm::dvec3> emitterTri;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    bool texelEmitter = false;
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1] && !texelEmitter;
         ++p)
      texelEmitter = !split.texelEmitter.empty() && split.texelEmitter[p];
    if (texelEmitter) {
      const Surface& f = surfaces.surfaces[s];
      std::vector<glm::dvec3> corners;
      for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t)
        for (int k = 0; k < 3; ++k) {
          const glm::dvec3 c = surfaces.corner(level, t, k);
          if (std::find(corners.begin(), corners.end(), c) == corners.end()) corners.push_back(c);
        }
      const size_t keep = std::min<size_t>(corners.size(), 8),
                   stride = corners.size() / std::max<size_t>(keep, 1);
      for (size_t k = 0; k < keep; ++k)
        outline.push_back(corners[k * stride] + 1e-3 * (f.origin - corners[k * stride]));
      for (const glm::dvec3& c : corners)
        outlineRadius[s] = std::max(outlineRadius[s], glm::length(c - f.origin));
      bool uniform = level.materials[f.material].emissionTexture.texture == kInvalidId;
      for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1] && uniform; ++p)
        // Equal up to the rounding of each patch's area average (E a / a need not give E back).
        uniform = glm::all(glm::lessThanEqual(
                      glm::abs(P.emission[p] - P.emission[P.surfacePatchOffsets[s]]),
                      1e-12 * glm::abs(P.emission[P.surfacePatchOffsets[s]]))) &&
                  split.texelEmitter[p];
      uniformEmitter[s] = uniform;
      if (uniform)
        for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t)
          for (int k = 0; k < 3; ++k) emitterTri.push_back(surfaces.corner(level, t, k));
    }
    outlineOffset[s + 1] = uint32_t(outline.size());
    emitterTriOffset[s + 1] = uint32_t(emitterTri.size());
  }

  // Indirect part per patch: never negative (rounding, or a direct estimate above the total),
  // and carried by the patch's exposed part only. A patch half under a block received its flux
  // on the visible half alone (the hemicube never saw the other), but its H spreads that flux
  // over its whole area: half the light the visible texels should get. So H is divided by the
  // share of the patch that is not enclosed in a solid (Occluder::enclosed at a k x k grid of
  // sub-points, k = 4: shares in steps of about 1/16). A patch with no exposed point keeps no
  // indirect light and is left out of the interpolation, like a patch nothing reached.
  std::vector<glm::dvec3> indirect(P.size());
  std::vector<uint8_t> exposedAny(P.size(), 1);
  parallelFor(P.size(), settings.threads, [&](size_t p, unsigned) {
    std::vector<SubSample> sub;
    patchSubSamples(P, PatchId(p), 4, &sub);
    double exposed = 0.0;
    for (const SubSample& q : sub)
      if (!occluder.enclosed(q.point, P.normal[p])) exposed += q.weight;
    const glm::dvec3 h = glm::max(r.H[p] - r.Hdirect[p], glm::dvec3(0.0));
    exposedAny[p] = exposed > 0.0;
    indirect[p] = exposed > 0.0 ? h / std::min(1.0, exposed) : glm::dvec3(0.0);
  });

  const double far = 2.0 * level.size() + 1.0;
  const bool clear = dynamic_cast<const NoOccluder*>(&occluder) != nullptr;
  std::vector<uint64_t> raysPerSurface(surfaces.surfaces.size(), 0),
      samplesPerSurface(surfaces.surfaces.size(), 0);
  // Largest surfaces first, so the dynamic schedule ends with small ones.
  std::vector<SurfaceId> order(surfaces.surfaces.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](SurfaceId a, SurfaceId b) {
    return uint64_t(out.surfaces[a].width) * out.surfaces[a].height >
           uint64_t(out.surfaces[b].width) * out.surfaces[b].height;
  });
  std::vector<Coverage> coverage(resolveThreads(settings.threads));
  parallelFor(
      order.size(), settings.threads,
      [&](size_t oi, unsigned worker) {
        const SurfaceId sid = order[oi];
        const Surface& s = surfaces.surfaces[sid];
        const SurfaceLightmap& m = out.surfaces[sid];
        const Material& mat = level.materials[s.material];
        Coverage& c = coverage[worker];
        computeCoverage(level, surfaces, s, m, N, &c);

        // Emitters that can light this surface: some vertex in front of its plane, and some corner
        // of the surface in front of the emitter.
        static const std::vector<uint32_t> kUnknown;
        const std::vector<uint32_t>& myRegions =
            split.surfaceRegions.empty() ? kUnknown : split.surfaceRegions[sid];
        auto sourceRegions = [](const std::vector<std::vector<uint32_t>>& all,
                                size_t k) -> const std::vector<uint32_t>& {
          return all.empty() ? kUnknown : all[k];
        };
        std::vector<uint32_t> mine;
        for (uint32_t e = 0; e < emitters.size(); ++e)
          if (canLight(level, surfaces, P, sid, emitters[e].patch) &&
              mayShareRegion(myRegions, sourceRegions(split.patchRegions, emitters[e].patch)))
            mine.push_back(e);
        std::vector<uint8_t> lightSeen(level.lights.size(), 0);
        for (size_t k = 0; k < level.lights.size(); ++k)
          lightSeen[k] = mayShareRegion(myRegions, sourceRegions(split.lightRegions, k));

        // Indirect light on the patch-grid vertices: the mean of the non-empty cells around each.
        // A patch that received nothing at all (H exactly 0) on a surface that is lit elsewhere is
        // hidden (the floor under a block, which no hemicube sees): it is left out, so its zero
        // does not darken the visible texels beside it; texels over it get the neighbours' light,
        // unseen.
        bool surfaceLit = false;
        for (PatchId p = P.surfacePatchOffsets[sid];
             p < P.surfacePatchOffsets[sid + 1] && !surfaceLit; ++p)
          surfaceLit = r.H[p] != glm::dvec3(0.0);
        auto usable = [&](PatchId p) {
          return p != kInvalidPatch && exposedAny[p] && (!surfaceLit || r.H[p] != glm::dvec3(0.0));
        };
        const glm::ivec2 g = P.gridSize[sid];
        const glm::dvec2 ext = s.boundsMax - s.boundsMin;
        const glm::dvec2 cell(ext.x / g.x, ext.y / g.y);
        std::vector<glm::dvec3> vtx(size_t(g.x + 1) * (g.y + 1), glm::dvec3(0.0));
        std::vector<uint8_t> vtxValid(vtx.size(), 0);
        const PatchId* cellPatch = &P.cellPatch[P.cellOffsets[sid]];
        for (int b = 0; b <= g.y; ++b)
          for (int a = 0; a <= g.x; ++a) {
            glm::dvec3 sum(0.0);
            int n = 0;
            for (int cb = b - 1; cb <= b; ++cb)
              for (int ca = a - 1; ca <= a; ++ca) {
                if (ca < 0 || cb < 0 || ca >= g.x || cb >= g.y) continue;
                const PatchId p = cellPatch[size_t(cb) * g.x + ca];
                if (!usable(p)) continue;
                sum += indirect[p];
                ++n;
              }
            if (!n) continue;
            glm::dvec3 value = sum / double(n);
            if (n < 4) {
              // At the surface's edge the mean of the cells around a vertex is their centre value,
              // not the vertex's: a falloff towards the edge (a room's corner) would be flattened
              // by half a cell. Instead a plane is fitted by least squares to the cells within two
              // cells of the vertex and evaluated there (linear extrapolation), kept within
              // [0, 2 x the largest of those cells] so a noisy fit cannot invent light.
              glm::dmat3 M(0.0);
              glm::dmat3 rhs(0.0);  // columns: channel; rows: (1, x, y) moments
              glm::dvec3 hi(0.0);
              int fitted = 0;
              for (int cb = b - 2; cb <= b + 1; ++cb)
                for (int ca = a - 2; ca <= a + 1; ++ca) {
                  if (ca < 0 || cb < 0 || ca >= g.x || cb >= g.y) continue;
                  const PatchId p = cellPatch[size_t(cb) * g.x + ca];
                  if (!usable(p)) continue;
                  const glm::dvec3 basis(1.0, ca + 0.5 - a, cb + 0.5 - b);
                  M += glm::outerProduct(basis, basis);
                  for (int ch = 0; ch < 3; ++ch) rhs[ch] += indirect[p][ch] * basis;
                  hi = glm::max(hi, indirect[p]);
                  ++fitted;
                }
              if (fitted >= 3 && std::abs(glm::determinant(M)) > 1e-9) {
                const glm::dmat3 inv = glm::inverse(M);
                for (int ch = 0; ch < 3; ++ch)
                  value[ch] = std::clamp((inv * rhs[ch]).x, 0.0, 2.0 * hi[ch]);
              }
            }
            vtx[size_t(b) * (g.x + 1) + a] = value;
            vtxValid[size_t(b) * (g.x + 1) + a] = 1;
          }
        auto indirectAt = [&](glm::dvec2 q) {
          const double gx = std::clamp((q.x - s.boundsMin.x) / cell.x, 0.0, double(g.x));
          const double gy = std::clamp((q.y - s.boundsMin.y) / cell.y, 0.0, double(g.y));
          const int a = std::min(int(gx), g.x - 1), b = std::min(int(gy), g.y - 1);
          const double tx = gx - a, ty = gy - b;
          glm::dvec3 sum(0.0);
          double w = 0.0;
          const double wts[4] = {(1 - tx) * (1 - ty), tx * (1 - ty), (1 - tx) * ty, tx * ty};
          const size_t ids[4] = {size_t(b) * (g.x + 1) + a, size_t(b) * (g.x + 1) + a + 1,
                                 size_t(b + 1) * (g.x + 1) + a, size_t(b + 1) * (g.x + 1) + a + 1};
          for (int k = 0; k < 4; ++k)
            if (vtxValid[ids[k]]) {
              sum += wts[k] * vtx[ids[k]];
              w += wts[k];
            }
          if (w > 0.0) return sum / w;
          // No vertex of this cell touches a patch (a texel outside every cell's reach): its own
          // cell.
          const PatchId p = cellPatch[size_t(b) * g.x + a];
          return p == kInvalidPatch ? glm::dvec3(0.0) : indirect[p];
        };

        uint64_t rays = 0, samples = 0;
        std::vector<glm::dvec2> pts;
        std::vector<double> ff(mine.size()), vis(mine.size());
        std::vector<glm::dvec3> ends;
        std::vector<uint8_t> blocked;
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
            glm::dvec3 H(0.0);
            for (const glm::dvec2& q : pts) {
              const glm::dvec3 x = s.fromPlane(q);
              glm::dvec3 h = indirectAt(q);
              // Per emitting surface: coarse visibility for all its patches; where they disagree or
              // any is partly visible (a penumbra), the fine points of every patch decide.
              for (size_t ea = 0; ea < mine.size();) {
                const SurfaceId es = P.surface[emitters[mine[ea]].patch];
                size_t eb = ea;
                while (eb < mine.size() && P.surface[emitters[mine[eb]].patch] == es) ++eb;
                bool lit = false, shadowed = false;
                // Visible share of each patch from a set of its points (coarse or fine), traced
                // together.
                auto visibility = [&](bool fine) {
                  if (clear) {  // nothing can block: every patch fully visible, no ray traced
                    for (size_t k = ea; k < eb; ++k) vis[k - ea] = ff[k - ea] > 0.0 ? 1.0 : 0.0;
                    return;
                  }
                  ends.clear();
                  for (size_t k = ea; k < eb; ++k) {
                    const TexelEmitter& te = emitters[mine[k]];
                    if (!(ff[k - ea] > 0.0)) continue;
                    const uint32_t first = fine ? te.firstFine : te.firstPoint,
                                   count = fine ? te.fineCount : te.pointCount;
                    for (uint32_t pt = first; pt < first + count; ++pt)
                      ends.push_back(points[pt].point);
                  }
                  blocked.resize(ends.size());
                  occluder.occludedMany(x, ends.data(), ends.size(), blocked.data());
                  rays += ends.size();
                  size_t at = 0;
                  for (size_t k = ea; k < eb; ++k) {
                    const TexelEmitter& te = emitters[mine[k]];
                    vis[k - ea] = 0.0;
                    if (!(ff[k - ea] > 0.0)) continue;
                    const uint32_t first = fine ? te.firstFine : te.firstPoint,
                                   count = fine ? te.fineCount : te.pointCount;
                    for (uint32_t pt = first; pt < first + count; ++pt, ++at)
                      if (!blocked[at]) vis[k - ea] += points[pt].weight;
                    lit = lit || vis[k - ea] > 0.0;
                    shadowed = shadowed || vis[k - ea] < 1.0 - 1e-12;
                  }
                };
                auto exactFormFactors = [&] {
                  for (size_t k = ea; k < eb; ++k) {
                    const TexelEmitter& te = emitters[mine[k]];
                    double f = 0.0;
                    for (uint32_t piece = P.pieceOffsets[te.patch];
                         piece < P.pieceOffsets[te.patch + 1]; ++piece)
                      f += pointToPolygonFormFactor(
                          x, s.normal, &P.vertices[P.vertexOffsets[piece]],
                          P.vertexOffsets[piece + 1] - P.vertexOffsets[piece]);
                    ff[k - ea] = f;
                  }
                };
                bool uniform = uniformEmitter[es] &&
                               eb - ea == P.surfacePatchOffsets[es + 1] - P.surfacePatchOffsets[es];
                double surfaceF = 0.0;
                if (uniform) {
                  for (uint32_t t = emitterTriOffset[es]; t < emitterTriOffset[es + 1]; t += 3)
                    surfaceF += pointToPolygonFormFactor(x, s.normal, &emitterTri[t], 3);
                  if (!(surfaceF > 0.0)) {
                    ea = eb;
                    continue;  // wholly behind this point's horizon
                  }
                  // Coarse points of the patches whose centre is above the horizon (a patch cut by
                  // the horizon contributes at grazing cosine only).
                  bool any = false;
                  for (size_t k = ea; k < eb; ++k) {
                    ff[k - ea] = glm::dot(s.normal, P.centroid[emitters[mine[k]].patch] - x) > 0.0
                                     ? 1.0
                                     : 0.0;
                    any = any || ff[k - ea] > 0.0;
                  }
                  if (!any) {  // above the horizon only in part of a patch: the exact path below
                    uniform = false;
                    exactFormFactors();
                  }
                } else {
                  exactFormFactors();
                }
                visibility(false);
                // All coarse points agree: the outline may still show the start of a penumbra. Only
                // for an emitter seen wider than kOutlineAngle: a smaller one's penumbra is
                // narrower than 1/20 of the blocker's distance, and its coarse points already
                // bracket it.
                constexpr double kOutlineAngle = 0.05;
                const double seen = outlineRadius[es] /
                                    std::max(glm::length(surfaces.surfaces[es].origin - x), 1e-300);
                if (!clear && !(lit && shadowed) && outlineOffset[es + 1] > outlineOffset[es] &&
                    seen > kOutlineAngle) {
                  const uint32_t o0 = outlineOffset[es], on = outlineOffset[es + 1] - o0;
                  blocked.resize(on);
                  occluder.occludedMany(x, &outline[o0], on, blocked.data());
                  rays += on;
                  for (uint32_t k = 0; k < on; ++k) {
                    lit = lit || !blocked[k];
                    shadowed = shadowed || blocked[k];
                  }
                }
                if (uniform && !(lit && shadowed)) {
                  // Every point agrees: the whole emitter is visible (or none of it is).
                  if (lit || clear) h += P.emission[emitters[mine[ea]].patch] * surfaceF;
                  ea = eb;
                  continue;
                }
                if (uniform) exactFormFactors();  // a penumbra: per patch, as below
                if (lit && shadowed) visibility(true);
                for (size_t k = ea; k < eb; ++k)
                  if (ff[k - ea] > 0.0)
                    h += P.emission[emitters[mine[k]].patch] * (ff[k - ea] * vis[k - ea]);
                ea = eb;
              }
              for (size_t k = 0; k < level.lights.size(); ++k) {
                if (!lightSeen[k]) continue;
                const PunctualLight& l = level.lights[k];
                glm::dvec3 dir(0.0);
                double dist = 0.0;
                const glm::dvec3 e = punctualIrradiance(l, x, s.normal, &dir, &dist);
                if (e == glm::dvec3(0.0)) continue;
                if (clear) {
                  h += e;
                  continue;
                }
                ++rays;
                if (!occluder.occludedRay(x, dir, std::isfinite(dist) ? dist : far)) h += e;
              }
              H += h;
            }
            H /= double(pts.size());
            samples += pts.size();
            const glm::dvec2 centre = c.centroid[idx];
            glm::dvec3 rho = materialAt(level, surfaces, s, c.triangle[idx], centre,
                                        mat.reflectance, mat.reflectanceTexture);
            rho = glm::min(rho, glm::dvec3(settings.maxReflectance));
            const glm::dvec3 E = materialAt(level, surfaces, s, c.triangle[idx], centre,
                                            mat.emission, mat.emissionTexture);
            const size_t t = m.firstTexel + idx;
            out.H[t] = glm::vec3(H);
            out.B[t] = glm::vec3(E + rho * H);
            out.coverage[t] = float(std::min(1.0, c.area[idx] / (m.texelSize * m.texelSize)));
          }
        raysPerSurface[sid] = rays;
        samplesPerSurface[sid] = samples;

        // Dilation: each pass gives every empty texel with filled 8-neighbours their mean, so the
        // border (and holes of concave surfaces) carries the nearest lit values and bilinear
        // filtering across the edge of the covered area never blends in black.
        std::vector<uint8_t> filled(size_t(m.width) * m.height);
        for (size_t k = 0; k < filled.size(); ++k)
          filled[k] = out.coverage[m.firstTexel + k] > 0.0f;
        std::vector<uint8_t> nextFilled;
        for (bool changed = true; changed;) {
          changed = false;
          nextFilled = filled;
          for (int j = 0; j < m.height; ++j)
            for (int i = 0; i < m.width; ++i) {
              const size_t idx = size_t(j) * m.width + i;
              if (filled[idx]) continue;
              glm::vec3 h(0.0f), b(0.0f);
              int n = 0;
              for (int dj = -1; dj <= 1; ++dj)
                for (int di = -1; di <= 1; ++di) {
                  const int ni = i + di, nj = j + dj;
                  if (ni < 0 || nj < 0 || ni >= m.width || nj >= m.height) continue;
                  const size_t nidx = size_t(nj) * m.width + ni;
                  if (!filled[nidx]) continue;
                  h += out.H[m.firstTexel + nidx];
                  b += out.B[m.firstTexel + nidx];
                  ++n;
                }
              if (!n) continue;
              out.H[m.firstTexel + idx] = h / float(n);
              out.B[m.firstTexel + idx] = b / float(n);
              nextFilled[idx] = 1;
              changed = true;
            }
          filled.swap(nextFilled);
        }
      },
      progress, 1);
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    out.shadowRays += raysPerSurface[s];
    out.samples += samplesPerSurface[s];
  }
  for (float c : out.coverage) out.coveredTexels += c > 0.0f;

  // Atlas: the smallest power-of-two page that could hold everything at 80% fill (and the
  // largest lightmap), at most kMaxAtlasSize; what does not fit goes to further pages.
  int maxSide = 1;
  for (const SurfaceLightmap& m : out.surfaces) maxSide = std::max({maxSide, m.width, m.height});
  int size = settings.atlasSize;
  if (size <= 0) {
    size = kMinAtlasSize;
    while (size < kMaxAtlasSize && (double(size) * size * 0.8 < texels || size < maxSide))
      size *= 2;
  }
  if (size < maxSide)
    throw UsageError(fmt::format(
        "--atlas-size {} is smaller than the largest surface lightmap ({} texels with padding); "
        "raise it or lower --max-lightmap-size",
        size, maxSide));
  out.atlasSize = size;
  std::vector<stbrp_rect> rects;
  for (SurfaceId s = 0; s < out.surfaces.size(); ++s)
    rects.push_back({int(s), out.surfaces[s].width, out.surfaces[s].height, 0, 0, 0});
  std::vector<stbrp_node> nodes(static_cast<size_t>(size));
  while (!rects.empty()) {
    stbrp_context ctx;
    int used = 0;
    stbrp_init_target(&ctx, size, size, nodes.data(), int(nodes.size()));
    stbrp_pack_rects(&ctx, rects.data(), int(rects.size()));
    std::vector<stbrp_rect> left;
    for (const stbrp_rect& rc : rects) {
      if (!rc.was_packed) {
        left.push_back(rc);
        continue;
      }
      SurfaceLightmap& m = out.surfaces[size_t(rc.id)];
      m.page = out.pages;
      m.atlasX = rc.x;
      m.atlasY = rc.y;
      used = std::max(used, rc.y + rc.h);
    }
    out.pageHeight.push_back(std::min(size, (used + 3) / 4 * 4));
    BAKER_CHECK(left.size() < rects.size());  // every rect fits an empty page (size >= maxSide)
    rects.swap(left);
    ++out.pages;
  }
  double pageTexels = 0.0;
  for (int h : out.pageHeight) pageTexels += double(size) * h;
  out.fill = double(out.coveredTexels) / pageTexels;
  return out;
}

glm::dvec2 atlasUV(const Lightmaps& maps, SurfaceId s, glm::dvec2 q) {
  const SurfaceLightmap& m = maps.surfaces[s];
  const glm::dvec2 px = glm::dvec2(m.atlasX, m.atlasY) + (q - m.origin) / m.texelSize;
  return {px.x / maps.atlasSize, px.y / maps.pageHeight[m.page]};
}

std::vector<float> atlasPage(const Lightmaps& maps, uint32_t page, bool radiosity) {
  const int size = maps.atlasSize;
  std::vector<float> img(size_t(size) * size_t(maps.pageHeight[page]) * 3, 0.0f);
  const std::vector<glm::vec3>& src = radiosity ? maps.B : maps.H;
  for (const SurfaceLightmap& m : maps.surfaces) {
    if (m.page != page) continue;
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i) {
        const glm::vec3 v = src[m.firstTexel + size_t(j) * m.width + i];
        float* px = &img[(size_t(m.atlasY + j) * size + size_t(m.atlasX + i)) * 3];
        px[0] = v.x;
        px[1] = v.y;
        px[2] = v.z;
      }
  }
  return img;
}

double autoExposure(const Lightmaps& maps, const Patches& P, const Surfaces& surfaces) {
  std::vector<float> lum;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    bool emits = false;
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1] && !emits; ++p)
      emits = P.emission[p] != glm::dvec3(0.0);
    if (emits) continue;
    const SurfaceLightmap& m = maps.surfaces[s];
    for (uint64_t t = m.firstTexel; t < m.firstTexel + uint64_t(m.width) * m.height; ++t)
      if (maps.coverage[t] > 0.0f)
        lum.push_back(0.2126f * maps.B[t].x + 0.7152f * maps.B[t].y + 0.0722f * maps.B[t].z);
  }
  if (lum.empty()) return 1.0;
  const size_t k = std::min(lum.size() - 1, size_t(0.99 * double(lum.size())));
  std::nth_element(lum.begin(), lum.begin() + long(k), lum.end());
  return lum[k] > 0.0f ? 0.8 / lum[k] : 1.0;
}

}  // namespace baker
