// Emitting surfaces as light sources for texels, and the split of emitters between texels and
// patches.
//
// Direct light from an emitting patch j at a point x with normal n is E_j F(x -> j) V, with F
// Lambert's contour integral over j's pieces (Baum, Rushmeier & Winget 1989, eq. 2) and V the
// share of visibility points on j that x sees: the same estimator as the ray-cast form factors,
// so soft shadows come out of several points per emitter. Each patch has two sets of points: a
// coarse k x k grid, and a fine 2k x 2k one used only where a few points first disagree (the
// penumbra), so shadows get fine gradations for the price of those few almost everywhere. The
// few: the coarse grid for an emitter seen small, its outline and centre for one seen wide.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "bspray/portals.h"
#include "common/colour.h"
#include "common/contour.h"
#include "common/numeric.h"
#include "light/light.h"
#include "light/sources.h"

namespace baker {
namespace {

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

// An emitting patch lit per texel and its visibility points (into EmitterSurface::points_).
struct TexelEmitter {
  PatchId patch;
  uint32_t firstPoint, pointCount;  // coarse points
  uint32_t firstFine, fineCount;    // fine points
};

// One emitting surface's texel-emitter patches: the parts of this source.
class EmitterSurface final : public LightSource {
 public:
  EmitterSurface(const Level& level, const Surfaces& surfaces, const Patches& P, SurfaceId s,
                 const DirectSplit& split, std::shared_ptr<const SourceRegions> regions,
                 int emitterPoints);

  void select(SurfaceId s, std::vector<uint32_t>* parts) const override {
    parts->clear();
    const std::vector<uint32_t>& mine = regionsOf(regions_->surface, s);
    for (uint32_t e = 0; e < emitters_.size(); ++e)
      if (canLight(level_, surfaces_, P_, s, emitters_[e].patch) &&
          mayShareRegion(mine, regionsOf(regions_->patch, emitters_[e].patch)))
        parts->push_back(e);
  }

  void addIrradiance(const glm::dvec3& x, const glm::dvec3& n, const std::vector<uint32_t>& parts,
                     ShadowRays& rays, LightScratch& scratch, glm::dvec3* sum) const override;

  bool carriedByFormFactors() const override { return true; }
  bool empty() const { return emitters_.empty(); }

 private:
  void exactFormFactors(const glm::dvec3& x, const glm::dvec3& n,
                        const std::vector<uint32_t>& parts, std::vector<double>* ff) const;
  // Visible share of each part from its coarse or fine points, traced together; sets lit when
  // some part is partly visible and shadowed when some part is partly hidden.
  void visibility(const glm::dvec3& x, const std::vector<uint32_t>& parts, bool fine,
                  ShadowRays& rays, LightScratch& scratch, bool* lit, bool* shadowed) const;
  // The same question from the outline points and the centre only (addIrradiance says when).
  void detectFromOutline(const glm::dvec3& x, ShadowRays& rays, LightScratch& scratch, bool* lit,
                         bool* shadowed) const;

  const Level& level_;
  const Surfaces& surfaces_;
  const Patches& P_;
  SurfaceId surface_;
  std::shared_ptr<const SourceRegions> regions_;
  std::vector<TexelEmitter> emitters_;
  std::vector<SubSample> points_;
  // Outline points: the surface's corners, pulled 1e-3 of the way to its centre so they lie on
  // it. They only *detect* a penumbra (the first occluded point as a blocker's shadow reaches
  // an emitter is on its outline, which patch centroids miss by half a patch, leaving a jagged
  // edge where the coarse set switched to the fine one too late).
  std::vector<glm::dvec3> outline_;
  double outlineRadius_ = 0.0;  // largest corner distance from the surface's origin
  // Uniform (one emission over the whole surface): where every coarse point agrees, the sum of
  // the patches' form factors is the surface's, computed from its few triangles instead of all
  // its patches (7 x 7 patches on a lamp: 2 integrals, not 49).
  bool uniform_ = false;
  std::vector<glm::dvec3> triangles_;
  // Its outline as directed edges (outlineEdges) and its distinct corners: where every corner is
  // in front of a point, the outline's contour integral is the triangles' sum (a quad's 4 edge
  // terms instead of 6, a hexagon's 6 instead of 12).
  std::vector<glm::dvec3> outlineEdges_, corners_;
  glm::dvec3 centre_{0.0};  // the point detectFromOutline adds to the outline
};

EmitterSurface::EmitterSurface(const Level& level, const Surfaces& surfaces, const Patches& P,
                               SurfaceId s, const DirectSplit& split,
                               std::shared_ptr<const SourceRegions> regions, int emitterPoints)
    : level_(level), surfaces_(surfaces), P_(P), surface_(s), regions_(std::move(regions)) {
  const int k = emitterGrid(P, s, emitterPoints);
  std::vector<SubSample> scratch;
  for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p) {
    if (split.texelEmitter.empty() || !split.texelEmitter[p]) continue;
    TexelEmitter e{p, uint32_t(points_.size()), 0, 0, 0};
    patchSubSamples(P, p, k, &scratch);
    e.pointCount = uint32_t(scratch.size());
    points_.insert(points_.end(), scratch.begin(), scratch.end());
    patchSubSamples(P, p, 2 * k, &scratch);
    e.firstFine = uint32_t(points_.size());
    e.fineCount = uint32_t(scratch.size());
    points_.insert(points_.end(), scratch.begin(), scratch.end());
    emitters_.push_back(e);
  }
  if (emitters_.empty()) return;
  const Surface& f = surfaces.surfaces[s];
  std::vector<glm::dvec3> corners;
  for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t)
    for (int c = 0; c < 3; ++c) {
      const glm::dvec3 v = surfaces.corner(level, t, c);
      if (std::find(corners.begin(), corners.end(), v) == corners.end()) corners.push_back(v);
    }
  const size_t keep = std::min<size_t>(corners.size(), 8),
               stride = corners.size() / std::max<size_t>(keep, 1);
  for (size_t c = 0; c < keep; ++c)
    outline_.push_back(corners[c * stride] + eps::kOutlineInset * (f.origin - corners[c * stride]));
  for (const glm::dvec3& c : corners)
    outlineRadius_ = std::max(outlineRadius_, glm::length(c - f.origin));
  corners_ = corners;
  // The centre: the coarse point nearest the outline points' mean (a point of the emitter,
  // also where the surface is not convex).
  glm::dvec3 mean(0.0);
  for (const glm::dvec3& c : outline_) mean += c / double(outline_.size());
  double nearest = INFINITY;
  for (const TexelEmitter& te : emitters_)
    for (uint32_t pt = te.firstPoint; pt < te.firstPoint + te.pointCount; ++pt)
      if (glm::length(points_[pt].point - mean) < nearest) {
        nearest = glm::length(points_[pt].point - mean);
        centre_ = points_[pt].point;
      }
  bool uniform = level.materials[f.material].emissionTexture.texture == kInvalidId;
  const glm::dvec3 e0 = P.emission[P.surfacePatchOffsets[s]];
  for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1] && uniform; ++p)
    // Equal up to the rounding of each patch's area average (E a / a need not give E back).
    uniform = glm::all(glm::lessThanEqual(glm::abs(P.emission[p] - e0),
                                          eps::kUniformEmission * glm::abs(e0))) &&
              split.texelEmitter[p];
  uniform_ = uniform;
  if (uniform) {
    for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t)
      for (int c = 0; c < 3; ++c) triangles_.push_back(surfaces.corner(level, t, c));
    outlineEdges_ = outlineEdges(triangles_);
  }
}

void EmitterSurface::exactFormFactors(const glm::dvec3& x, const glm::dvec3& n,
                                      const std::vector<uint32_t>& parts,
                                      std::vector<double>* ff) const {
  for (size_t k = 0; k < parts.size(); ++k) {
    const TexelEmitter& te = emitters_[parts[k]];
    double f = 0.0;
    for (uint32_t piece = P_.pieceOffsets[te.patch]; piece < P_.pieceOffsets[te.patch + 1]; ++piece)
      f += pointToPolygonFormFactor(x, n, &P_.vertices[P_.vertexOffsets[piece]],
                                    P_.vertexOffsets[piece + 1] - P_.vertexOffsets[piece]);
    (*ff)[k] = f;
  }
}

void EmitterSurface::visibility(const glm::dvec3& x, const std::vector<uint32_t>& parts, bool fine,
                                ShadowRays& rays, LightScratch& sc, bool* lit,
                                bool* shadowed) const {
  if (!rays.occluder.canBlock()) {  // nothing can block: every part fully visible, no ray
    for (size_t k = 0; k < parts.size(); ++k) sc.vis[k] = sc.ff[k] > 0.0 ? 1.0 : 0.0;
    return;
  }
  sc.ends.clear();
  for (size_t k = 0; k < parts.size(); ++k) {
    const TexelEmitter& te = emitters_[parts[k]];
    if (!(sc.ff[k] > 0.0)) continue;
    const uint32_t first = fine ? te.firstFine : te.firstPoint,
                   count = fine ? te.fineCount : te.pointCount;
    for (uint32_t pt = first; pt < first + count; ++pt) sc.ends.push_back(points_[pt].point);
  }
  sc.blocked.resize(sc.ends.size());
  rays.occluder.occludedMany(x, sc.ends.data(), sc.ends.size(), sc.blocked.data());
  rays.traced += sc.ends.size();
  size_t at = 0;
  for (size_t k = 0; k < parts.size(); ++k) {
    const TexelEmitter& te = emitters_[parts[k]];
    sc.vis[k] = 0.0;
    if (!(sc.ff[k] > 0.0)) continue;
    const uint32_t first = fine ? te.firstFine : te.firstPoint,
                   count = fine ? te.fineCount : te.pointCount;
    for (uint32_t pt = first; pt < first + count; ++pt, ++at)
      if (!sc.blocked[at]) sc.vis[k] += points_[pt].weight;
    *lit = *lit || sc.vis[k] > 0.0;
    *shadowed = *shadowed || sc.vis[k] < 1.0 - eps::kFullyVisible;
  }
}

void EmitterSurface::detectFromOutline(const glm::dvec3& x, ShadowRays& rays, LightScratch& sc,
                                       bool* lit, bool* shadowed) const {
  sc.ends.assign(outline_.begin(), outline_.end());
  sc.ends.push_back(centre_);
  sc.blocked.resize(sc.ends.size());
  rays.occluder.occludedMany(x, sc.ends.data(), sc.ends.size(), sc.blocked.data());
  rays.traced += sc.ends.size();
  for (size_t k = 0; k < sc.ends.size(); ++k) {
    *lit = *lit || !sc.blocked[k];
    *shadowed = *shadowed || sc.blocked[k];
  }
}

void EmitterSurface::addIrradiance(const glm::dvec3& x, const glm::dvec3& n,
                                   const std::vector<uint32_t>& parts, ShadowRays& rays,
                                   LightScratch& sc, glm::dvec3* h) const {
  if (parts.empty()) return;
  // Emission leaves the front only (SPEC.md): a point behind the emitter's plane sees its back.
  // The contour integral is blind to the side (it takes |F|), and canLight only asks whether
  // some corner of the receiving surface is in front, so this is per point: a Quake light
  // fixture's side faces lit the ceiling above them, up to 100 times its true direct light on
  // pandora's ceiling patches.
  const Surface& emitter = surfaces_.surfaces[surface_];
  if (!(glm::dot(emitter.normal, x) - emitter.offset > 0.0)) return;
  sc.ff.resize(std::max(sc.ff.size(), parts.size()));
  sc.vis.resize(std::max(sc.vis.size(), parts.size()));
  const bool clear = !rays.occluder.canBlock();
  const uint32_t all = P_.surfacePatchOffsets[surface_ + 1] - P_.surfacePatchOffsets[surface_];
  bool uniform = uniform_ && parts.size() == all;
  // Is the emitter partly hidden (a penumbra: then its fine points measure how much) or, if
  // not, seen at all? Outside a penumbra every point agrees, so the points that ask only need
  // to find one: for an emitter seen wider than kOutlineAngle, its outline (where a blocker's
  // shadow first reaches it, or where it first shows past one: patch centroids miss that by
  // half a patch, leaving a jagged edge where the fine points came in too late) and its centre
  // (a blocker across its middle). For a smaller one, its coarse points: its penumbra is
  // narrower than 1/20 of the blocker's distance, and they bracket it.
  //
  // The rays are asked before the contour integrals: most emitters a point could see are wholly
  // hidden from it (88% of the evaluations on pandora), and their light is 0 whatever their form
  // factor. So here only what the rays need: for a uniform emitter whether any corner is above
  // the point's horizon (else its form factor is 0) and which patch centres are; for the coarse
  // points of a non-uniform one, each patch's form factor (a patch below the horizon is not
  // asked about).
  const double seen =
      outlineRadius_ /
      std::max(glm::length(surfaces_.surfaces[surface_].origin - x), eps::kTinyPositive);
  const bool fromOutline = !clear && !outline_.empty() && seen > eps::kOutlineAngle;
  // For a uniform emitter: whether every corner is above the point's horizon (then its outline's
  // contour integral needs no clipping) and whether any is (else F = 0).
  bool allAbove = true;
  if (uniform) {
    bool anyAbove = false;
    for (const glm::dvec3& c : corners_) {
      const bool above = glm::dot(n, c - x) > 0.0;
      anyAbove = anyAbove || above;
      allAbove = allAbove && above;
    }
    if (!anyAbove) return;  // wholly on or behind this point's horizon: F = 0
    // Coarse points of the patches whose centre is above the horizon (a patch cut by the
    // horizon contributes at grazing cosine only).
    bool any = false;
    for (size_t k = 0; k < parts.size(); ++k) {
      sc.ff[k] = glm::dot(n, P_.centroid[emitters_[parts[k]].patch] - x) > 0.0 ? 1.0 : 0.0;
      any = any || sc.ff[k] > 0.0;
    }
    if (!any) {  // above the horizon only in part of a patch: the exact path below
      uniform = false;
      exactFormFactors(x, n, parts, &sc.ff);
    }
  } else if (!fromOutline) {
    exactFormFactors(x, n, parts, &sc.ff);
  }
  bool lit = false, shadowed = false;
  if (fromOutline)
    detectFromOutline(x, rays, sc, &lit, &shadowed);
  else
    visibility(x, parts, false, rays, sc, &lit, &shadowed);
  if (!clear && !lit) return;  // every ray blocked: wholly hidden
  double surfaceF = 0.0;
  if (uniform) {
    if (allAbove)
      surfaceF = std::abs(edgeFormFactorSum(x, n, outlineEdges_.data(), outlineEdges_.size() / 2));
    else
      for (size_t t = 0; t < triangles_.size(); t += 3)
        surfaceF += pointToPolygonFormFactor(x, n, &triangles_[t], 3);
    if (!(surfaceF > 0.0)) return;  // wholly behind this point's horizon
  } else if (fromOutline) {
    exactFormFactors(x, n, parts, &sc.ff);
  }
  // Where the outline and centre agree, so does every part: wholly seen.
  if (fromOutline)
    for (size_t k = 0; k < parts.size(); ++k) sc.vis[k] = sc.ff[k] > 0.0 ? 1.0 : 0.0;
  if (uniform && !shadowed) {
    // Every point agrees: the whole emitter is visible.
    *h += P_.emission[emitters_[parts[0]].patch] * surfaceF;
    return;
  }
  if (uniform && parts.size() == 1)
    sc.ff[0] = surfaceF;  // a penumbra on the surface's one patch: its form factor is the surface's
  else if (uniform)
    exactFormFactors(x, n, parts, &sc.ff);  // a penumbra: per patch, as below
  if (lit && shadowed) visibility(x, parts, true, rays, sc, &lit, &shadowed);
  for (size_t k = 0; k < parts.size(); ++k)
    if (sc.ff[k] > 0.0) *h += P_.emission[emitters_[parts[k]].patch] * (sc.ff[k] * sc.vis[k]);
}

std::string splitReason(const DirectSplit& split, size_t emitters, double cost, double budget,
                        double fluxIn, double fluxAll) {
  if (emitters == 0) return "no emitting surfaces";
  if (split.texelEmitterSurfaces == 0)
    return fmt::format(
        "no emitting surface fits the budget of {:.0f} rays and edges per texel on average, so "
        "all {} stay in the patch solution (large emitters give smooth light; --simulate-all "
        "lights them per point)",
        budget, split.patchEmitterSurfaces);
  if (split.patchEmitterSurfaces == 0)
    return fmt::format(
        "{} lit per point: texels, and the patches' first bounce (cost {:.0f} of {:.0f} rays and "
        "edges per texel on average)",
        split.texelEmitterSurfaces == 1
            ? std::string("the one emitting surface is")
            : fmt::format("all {} emitting surfaces are", split.texelEmitterSurfaces),
        cost, budget);
  return fmt::format(
      "the {} brightest emitting surfaces ({:.1f}% of the emitted flux) are lit per point "
      "(texels, and the patches' first bounce); the other {} stay in the patch solution (budget "
      "{:.0f} rays and edges per texel on average)",
      split.texelEmitterSurfaces, 100.0 * fluxIn / fluxAll, split.patchEmitterSurfaces, budget);
}

}  // namespace

int emitterGrid(const Patches& P, SurfaceId s, int emitterPoints) {
  const uint32_t n = P.surfacePatchOffsets[s + 1] - P.surfacePatchOffsets[s];
  return std::max(1, int(std::lround(std::sqrt(double(emitterPoints) / std::max(1u, n)))));
}

DirectSplit chooseDirectSplit(const Level& level, const Surfaces& surfaces, const Patches& P,
                              double budget, int emitterPoints) {
  DirectSplit split;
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
    const int k = emitterGrid(P, s, emitterPoints);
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
    emitters.push_back({s, flux, perTexel * reach / std::max(totalArea, eps::kTinyPositive)});
  }
  std::sort(emitters.begin(), emitters.end(), [](const Emitter& a, const Emitter& b) {
    return a.flux > b.flux || (a.flux == b.flux && a.surface < b.surface);
  });
  double cost = 0.0, fluxIn = 0.0, fluxAll = 0.0;
  for (const Emitter& e : emitters) {
    fluxAll += e.flux;
    if (cost + e.cost > budget) {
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
  split.reason = splitReason(split, emitters.size(), cost, budget, fluxIn, fluxAll);
  return split;
}

void addEmitterSources(const Level& level, const Surfaces& surfaces, const Patches& P,
                       const DirectSplit& split,
                       const std::shared_ptr<const SourceRegions>& regions, int emitterPoints,
                       LightSources* out) {
  if (split.texelEmitter.empty()) return;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    auto e = std::make_unique<EmitterSurface>(level, surfaces, P, s, split, regions, emitterPoints);
    if (!e->empty()) out->sources.push_back(std::move(e));
  }
}

}  // namespace baker
