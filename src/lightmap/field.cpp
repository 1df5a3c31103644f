// The indirect field: the patch solution's H - Hdirect as a smooth function over each surface,
// the classic radiosity display step (Cohen & Wallace 1993, "Radiosity and Realistic Image
// Synthesis", sec. 9.2: vertex radiosities by averaging the adjacent elements, then bilinear
// interpolation), with a least-squares plane at surface edges and the exposed-share correction
// for patches partly inside solids.
#include <algorithm>
#include <cmath>

#include "common/numeric.h"
#include "lightmap/lightmap.h"

namespace baker {
namespace {

// At the surface's edge the mean of the cells around a vertex is their centre value, not the
// vertex's: a falloff towards the edge (a room's corner) would be flattened by half a cell.
// Instead a plane is fitted by least squares to the cells within two cells of the vertex and
// evaluated there (linear extrapolation), kept within [0, 2 x the largest of those cells] so a
// noisy fit cannot invent light. Returns false (keep the mean) when the fit is ill-posed.
bool edgePlaneFit(const PatchId* cellPatch, glm::ivec2 g, int a, int b,
                  const std::vector<glm::dvec3>& indirect, const std::vector<uint8_t>& usable,
                  glm::dvec3* value) {
  glm::dmat3 M(0.0);
  glm::dmat3 rhs(0.0);  // columns: channel; rows: (1, x, y) moments
  glm::dvec3 hi(0.0);
  int fitted = 0;
  for (int cb = b - 2; cb <= b + 1; ++cb)
    for (int ca = a - 2; ca <= a + 1; ++ca) {
      if (ca < 0 || cb < 0 || ca >= g.x || cb >= g.y) continue;
      const PatchId p = cellPatch[size_t(cb) * g.x + ca];
      if (p == kInvalidPatch || !usable[p]) continue;
      const glm::dvec3 basis(1.0, ca + 0.5 - a, cb + 0.5 - b);
      M += glm::outerProduct(basis, basis);
      for (int ch = 0; ch < 3; ++ch) rhs[ch] += indirect[p][ch] * basis;
      hi = glm::max(hi, indirect[p]);
      ++fitted;
    }
  if (fitted < 3 || !(std::abs(glm::determinant(M)) > eps::kPlaneFitDeterminant)) return false;
  const glm::dmat3 inv = glm::inverse(M);
  for (int ch = 0; ch < 3; ++ch) (*value)[ch] = std::clamp((inv * rhs[ch]).x, 0.0, 2.0 * hi[ch]);
  return true;
}

}  // namespace

PatchField::PatchField(const Surfaces& surfaces, const Patches& P, const Radiosity& r,
                       const std::vector<double>& share, unsigned threads,
                       const std::vector<SmoothEdge>& smoothEdges)
    : surfaces_(surfaces), P_(P), edges_(smoothEdges), share_(share) {
  edgeOffsets_.assign(surfaces.surfaces.size() + 1, 0);
  for (const SmoothEdge& e : edges_) ++edgeOffsets_[e.a + 1], ++edgeOffsets_[e.b + 1];
  for (size_t s = 0; s < surfaces.surfaces.size(); ++s) edgeOffsets_[s + 1] += edgeOffsets_[s];
  edgeOfSurface_.resize(edgeOffsets_.back());
  {
    std::vector<uint32_t> fill(edgeOffsets_.begin(), edgeOffsets_.end() - 1);
    for (uint32_t i = 0; i < edges_.size(); ++i) {
      edgeOfSurface_[fill[edges_[i].a]++] = i;
      edgeOfSurface_[fill[edges_[i].b]++] = i;
    }
  }
  // A patch with no exposed point keeps no indirect light (exposedIndirect) and is left out of
  // the interpolation below, like a patch nothing reached.
  indirect_ = exposedIndirect(P, r.H, r.Hdirect, share_);
  const size_t count = surfaces.surfaces.size();
  for (SurfaceId s = 0; s < count; ++s)
    vertexOffsets_.push_back(vertexOffsets_.back() +
                             uint64_t(P.gridSize[s].x + 1) * (P.gridSize[s].y + 1));
  vertex_.assign(vertexOffsets_.back(), glm::dvec3(0.0));
  vertexValid_.assign(vertexOffsets_.back(), 0);
  // A patch that received nothing at all (H exactly 0) on a surface that is lit elsewhere is
  // hidden (the floor under a block, which no hemicube sees): it is left out, so its zero does
  // not darken the visible texels beside it; texels over it get the neighbours' light, unseen.
  std::vector<uint8_t> usable(P.size(), 0);
  parallelFor(count, threads, [&](size_t sid, unsigned) {
    bool surfaceLit = false;
    for (PatchId p = P.surfacePatchOffsets[sid]; p < P.surfacePatchOffsets[sid + 1] && !surfaceLit;
         ++p)
      surfaceLit = r.H[p] != glm::dvec3(0.0);
    for (PatchId p = P.surfacePatchOffsets[sid]; p < P.surfacePatchOffsets[sid + 1]; ++p)
      usable[p] = exposedShare(p) > 0.0 && (!surfaceLit || r.H[p] != glm::dvec3(0.0));
  });
  // On a surface refinement split (Patches::gridFactor K > 1) the grid is K times finer and an
  // unsplit patch covers K x K of its cells: its value holds over its middle, bilinear towards
  // its neighbours (the patch-size grid's own field there was tried and was worse: docs,
  // "Error-driven refinement").
  parallelFor(count, threads, [&](size_t sid, unsigned) {
    const glm::ivec2 g = P.gridSize[sid];
    glm::dvec3* vtx = &vertex_[vertexOffsets_[sid]];
    uint8_t* valid = &vertexValid_[vertexOffsets_[sid]];
    const PatchId* cellPatch = &P.cellPatch[P.cellOffsets[sid]];
    for (int b = 0; b <= g.y; ++b)
      for (int a = 0; a <= g.x; ++a) {
        glm::dvec3 sum(0.0);
        int n = 0;
        for (int cb = b - 1; cb <= b; ++cb)
          for (int ca = a - 1; ca <= a; ++ca) {
            if (ca < 0 || cb < 0 || ca >= g.x || cb >= g.y) continue;
            const PatchId p = cellPatch[size_t(cb) * g.x + ca];
            if (p == kInvalidPatch || !usable[p]) continue;
            sum += indirect_[p];
            ++n;
          }
        if (!n) continue;
        glm::dvec3 value = sum / double(n);
        if (n < 4) edgePlaneFit(cellPatch, g, a, b, indirect_, usable, &value);
        vtx[size_t(b) * (g.x + 1) + a] = value;
        valid[size_t(b) * (g.x + 1) + a] = 1;
      }
  });
}

// Across an edge shared with a surface at a shallow crease (SmoothEdge) the two fields, each
// interpolated from its own patches, need not meet: a visible line (the Cornell box's left
// wall, one wall cut in two triangles that are not quite coplanar). Within one patch cell of
// the nearest such edge the value is blended with the other surface's field at the nearest
// point of the edge, by weight 1/2 at the edge falling linearly to 0 a cell away. At the edge
// both sides then read (own + other) / 2 at the same point, the same number: continuous. The
// true irradiance differs across a crease under kSmoothEdgeDegrees by at most its cosine.
glm::dvec3 PatchField::at(SurfaceId sid, glm::dvec2 q) const {
  const glm::dvec3 own = ownAt(sid, q);
  const uint32_t first = edgeOffsets_[sid], last = edgeOffsets_[sid + 1];
  if (first == last) return own;
  const Surface& s = surfaces_.surfaces[sid];
  const glm::ivec2 g = P_.gridSize[sid];
  const glm::dvec2 ext = s.boundsMax - s.boundsMin;
  const double band = std::sqrt((ext.x / g.x) * (ext.y / g.y));
  const glm::dvec3 x = s.fromPlane(q);
  double best = band;
  glm::dvec3 foot(0.0);
  SurfaceId other = sid;
  for (uint32_t k = first; k < last; ++k) {
    const SmoothEdge& e = edges_[edgeOfSurface_[k]];
    const glm::dvec3 d = e.to - e.from;
    const double t =
        std::clamp(glm::dot(x - e.from, d) / std::max(glm::dot(d, d), 1e-300), 0.0, 1.0);
    const glm::dvec3 f = e.from + t * d;
    const double dist = glm::length(x - f);
    if (dist < best) {
      best = dist;
      foot = f;
      other = e.a == sid ? e.b : e.a;
    }
  }
  if (other == sid) return own;
  const double w = 0.5 * (1.0 - best / band);
  const Surface& o = surfaces_.surfaces[other];
  return (1.0 - w) * own + w * ownAt(other, o.toPlane(foot));
}

glm::dvec3 PatchField::ownAt(SurfaceId sid, glm::dvec2 q) const {
  const Surface& s = surfaces_.surfaces[sid];
  const glm::ivec2 g = P_.gridSize[sid];
  const glm::dvec2 ext = s.boundsMax - s.boundsMin;
  const glm::dvec2 cell(ext.x / g.x, ext.y / g.y);
  const glm::dvec3* vtx = &vertex_[vertexOffsets_[sid]];
  const uint8_t* valid = &vertexValid_[vertexOffsets_[sid]];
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
    if (valid[ids[k]]) {
      sum += wts[k] * vtx[ids[k]];
      w += wts[k];
    }
  if (w > 0.0) return sum / w;
  // No vertex of this cell touches a patch (a texel outside every cell's reach): its own cell.
  const PatchId p = P_.cellPatch[P_.cellOffsets[sid] + size_t(b) * g.x + a];
  return p == kInvalidPatch ? glm::dvec3(0.0) : indirect_[p];
}

}  // namespace baker
