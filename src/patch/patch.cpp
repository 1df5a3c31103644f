// Patch subdivision. For each surface: a uniform grid anchored at the surface's 2D bounds
// with ceil(extent / patchSize) cells per axis; each surface triangle is clipped against the
// cells its bounding box touches (Sutherland & Hodgman 1974, "Reentrant polygon clipping",
// four axis-aligned half-planes), so patch areas add up to the surface area exactly.
// Cells left with less than a tenth of a full cell are merged into their largest 4-neighbour
// (numeric.h kSliverCellFraction). Texture averages integrate the texture over each clipped
// piece with a stratified barycentric rule whose density follows the piece's texel footprint.
#include "patch/patch.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "common/check.h"
#include "common/numeric.h"
#include "common/polygon2.h"

namespace baker {
namespace {

using Poly2 = Polygon2;

// 50 million cells is about 10 GB of patches and far beyond any hemicube solve: a patch size
// that asks for more is a mistake, not a level.
constexpr double kMaxCells = 5e7;
// Cell budget of one surface: 16 cells per patch-size square of its area (a well-shaped surface
// uses about 1 to 4), and never fewer than 64.
constexpr double kSliverCellsPerArea = 16.0;
constexpr double kSliverCellsFloor = 64.0;

struct Piece {
  Poly2 poly;    // in the surface frame
  uint32_t tri;  // surface triangle it was cut from
};

struct Cell {
  std::vector<Piece> pieces;
  double area = 0.0;
  glm::dvec2 centroidSum{0.0};           // area-weighted
  glm::dvec3 rhoSum{0.0}, emitSum{0.0};  // area-weighted material averages
  int mergedInto = -1;
  bool absorbed = false;  // took in a sliver: its pieces reach beyond its rectangle
};

// Average of a texture over a 2D piece of surface triangle `tri`, via barycentric coordinates
// of the piece's points in that triangle. The piece is fanned into triangles; each is split
// into k^2 congruent sub-triangles sampled at their centroids: a midpoint rule, exact for linear
// variation. k is at least 16 because a bilinear texture is only piecewise smooth (kinks at texel
// centres), even when a whole patch covers less than one texel; at most 32 (1024 samples), 2
// per texel side for large footprints.
glm::dvec3 textureAverage(const Level& level, const Surfaces& surfaces, const Surface& s,
                          const Piece& piece, const TextureRef& ref) {
  const Texture& tex = level.textures[ref.texture];
  const TriangleUVMap map = surfaces.uvMap(level, s, piece.tri, ref.texCoord);
  glm::dvec3 sum(0.0);
  double wsum = 0.0;
  const Poly2& poly = piece.poly;
  for (size_t i = 1; i + 1 < poly.size(); ++i) {
    const glm::dvec2 a = poly[0], b = poly[i], c = poly[i + 1];
    const double area = 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (c.x - a.x) * (b.y - a.y));
    if (area <= 0.0) continue;
    const glm::dvec2 ua = map.at(a), ub = map.at(b), uc = map.at(c);
    const double texels = 0.5 *
                          std::abs((ub.x - ua.x) * (uc.y - ua.y) - (uc.x - ua.x) * (ub.y - ua.y)) *
                          tex.width * tex.height;
    const int k = std::clamp(int(std::ceil(2.0 * std::sqrt(std::max(texels, 0.0)))), 16, 32);
    glm::dvec3 local(0.0);
    int count = 0;
    for (int i0 = 0; i0 < k; ++i0)
      for (int j0 = 0; j0 < k - i0; ++j0) {
        // Upright sub-triangle (i0, j0) and, where it exists, the inverted one beside it.
        const double bu = (i0 + 1.0 / 3.0) / k, bv = (j0 + 1.0 / 3.0) / k;
        local += sampleTexture(tex, ua + bu * (ub - ua) + bv * (uc - ua));
        ++count;
        if (i0 + j0 + 1 < k) {
          const double cu = (i0 + 2.0 / 3.0) / k, cv = (j0 + 2.0 / 3.0) / k;
          local += sampleTexture(tex, ua + cu * (ub - ua) + cv * (uc - ua));
          ++count;
        }
      }
    sum += area * local / double(count);
    wsum += area;
  }
  return wsum > 0.0 ? sum / wsum : glm::dvec3(1.0);
}

// Merges the convex pieces of one patch that share an edge wherever the union is still convex
// (the Hertel & Mehlhorn 1983 idea run in reverse: fewer, larger convex parts), so a hemicube
// draws one polygon where it drew several: pieces are the costly unit of a hemicube row on levels
// of many small triangles. Only internal edges go; every outer vertex stays bit-identical, so
// the edges neighbouring patches share are untouched. Two ends match within `tol` (their copies
// come from clipping the same triangle edge from either side and may differ by an ulp).
void mergeConvexPieces(std::vector<Poly2>& polys, double tol) {
  auto same = [tol](glm::dvec2 a, glm::dvec2 b) {
    return std::abs(a.x - b.x) <= tol && std::abs(a.y - b.y) <= tol;
  };
  auto convex = [](const Poly2& q, double sign) {
    const size_t n = q.size();
    double scale = 0.0;
    for (const glm::dvec2& v : q) scale = std::max({scale, std::abs(v.x), std::abs(v.y)});
    for (size_t k = 0; k < n; ++k) {
      const glm::dvec2 a = q[(k + n - 1) % n], b = q[k], c = q[(k + 1) % n];
      const double cr = (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x);
      const double dt = (b.x - a.x) * (c.x - b.x) + (b.y - a.y) * (c.y - b.y);
      // A reflex corner beyond rounding, or a collinear one that turns back (a spike);
      // straight-through collinear corners are kept as they are.
      if (sign * cr < -eps::kTurnRelative * scale * scale) return false;
      if (std::abs(cr) <= eps::kTurnRelative * scale * scale && dt <= 0.0) return false;
    }
    return true;
  };
  bool merged = true;
  Poly2 joined;
  while (merged && polys.size() > 1) {
    merged = false;
    for (size_t a = 0; a < polys.size() && !merged; ++a)
      for (size_t b = a + 1; b < polys.size() && !merged; ++b) {
        const Poly2 &A = polys[a], &B = polys[b];
        const double sign = polygonArea(A) >= 0.0 ? 1.0 : -1.0;
        for (size_t i = 0; i < A.size() && !merged; ++i)
          for (size_t j = 0; j < B.size() && !merged; ++j) {
            const size_t i1 = (i + 1) % A.size(), j1 = (j + 1) % B.size();
            if (!same(A[i], B[j1]) || !same(A[i1], B[j])) continue;
            // A from A[i1] round to A[i], then B strictly between B[j1] and B[j].
            joined.clear();
            for (size_t k = 0; k < A.size(); ++k) joined.push_back(A[(i1 + k) % A.size()]);
            for (size_t k = 2; k < B.size(); ++k) joined.push_back(B[(j + k) % B.size()]);
            if (!convex(joined, sign)) continue;
            polys[a] = joined;
            polys.erase(polys.begin() + long(b));
            merged = true;
          }
      }
  }
}

}  // namespace

double defaultPatchSize(const Surfaces& surfaces, double patchesPerLevel) {
  double total = 0.0;
  for (const Surface& s : surfaces.surfaces) total += s.area;
  double size = std::sqrt(total / patchesPerLevel);
  if (!(size > 0.0)) return 1.0;
  const double mag = std::pow(10.0, std::floor(std::log10(size)) - 1.0);
  return std::round(size / mag) * mag;
}

namespace {

// Clamps reflectance once per material, warning by name (SPEC.md).
std::vector<glm::dvec3> materialReflectances(const Level& level, const PatchSettings& settings,
                                             Patches* out) {
  std::vector<glm::dvec3> rhoOf(level.materials.size());
  for (size_t m = 0; m < level.materials.size(); ++m) {
    glm::dvec3 r = level.materials[m].reflectance;
    const glm::dvec3 c = glm::min(r, glm::dvec3(settings.maxReflectance));
    if (c != r)
      out->warnings.push_back(
          fmt::format("material '{}': reflectance [{}, {}, {}] is above {} {} and is clamped "
                      "(a closed scene with reflectance 1 has no finite solution)",
                      level.materials[m].name, r.r, r.g, r.b, settingName("max_reflectance"),
                      settings.maxReflectance));
    rhoOf[m] = r;
  }
  return rhoOf;
}

// Refuses absurd sizes before allocating a single cell (exit 4, SPEC.md).
void checkCellBudget(const Level& level, const Surfaces& surfaces, double ps) {
  double cellsTotal = 0.0;
  for (const Surface& s : surfaces.surfaces) {
    const glm::dvec2 ext = s.boundsMax - s.boundsMin;
    const double raw = std::max(1.0, std::ceil(ext.x / ps)) * std::max(1.0, std::ceil(ext.y / ps));
    cellsTotal +=
        std::min(raw, std::max(kSliverCellsFloor, kSliverCellsPerArea * s.area / (ps * ps)));
  }
  if (!(cellsTotal <= kMaxCells))
    throw ComputeError(level.path,
                       fmt::format("patch size {} would cut the level into {:.3g} grid "
                                   "cells (the limit is {:.0g}); use a larger {}",
                                   ps, cellsTotal, kMaxCells, settingName("patch_size")));
}

// The grid of surface s: cells of at most ps on a side. A sliver or sparse surface (a 91 km
// needle in a 0.5 m room, found by fuzzing) would get millions of near-empty cells: its grid is
// coarsened until it has at most max(kSliverCellsFloor, kSliverCellsPerArea * area / ps^2)
// cells, and that is said.
glm::ivec2 surfaceGrid(const Level& level, const Surface& s, double ps, Patches* out) {
  const glm::dvec2 ext = s.boundsMax - s.boundsMin;
  int nu = std::max(1, int(std::ceil(ext.x / ps - eps::kGridCountSlack)));
  int nv = std::max(1, int(std::ceil(ext.y / ps - eps::kGridCountSlack)));
  const double cellBudget = std::max(kSliverCellsFloor, kSliverCellsPerArea * s.area / (ps * ps));
  if (double(nu) * nv <= cellBudget) return {nu, nv};
  const double shrink = std::sqrt(double(nu) * nv / cellBudget);
  // Both axes shrink alike; one that reaches a single cell leaves the budget to the other.
  int nu2 = std::max(1, int(std::ceil(nu / shrink))),
      nv2 = std::max(1, int(std::ceil(nv / shrink)));
  nu2 = std::max(1, std::min(nu2, int(cellBudget / nv2)));
  nv2 = std::max(1, std::min(nv2, int(cellBudget / nu2)));
  out->warnings.push_back(fmt::format(
      "node '{}': a surface of area {:.3g} spans {:.3g} x {:.3g} units (a sliver); its grid is "
      "coarsened from {} x {} to {} x {} cells, so its patches exceed {} {}",
      level.nodes[s.node].name, s.area, ext.x, ext.y, nu, nv, nu2, nv2, settingName("patch_size"),
      ps));
  return {nu2, nv2};
}

// Each triangle of surface s clipped against the grid's cells, with the material averaged over
// each piece (textures included) and accumulated per cell.
struct CellClipper {
  CellClipper(const Level& l, const Surfaces& s, const PatchSettings& ps,
              const std::vector<glm::dvec3>& rho)
      : level(l), surfaces(s), settings(ps), rhoOf(rho) {}
  const Level& level;
  const Surfaces& surfaces;
  const PatchSettings& settings;
  const std::vector<glm::dvec3>& rhoOf;
  bool warnedTextureClamp = false;
  Poly2 bufA, bufB;

  void clip(const Surface& s, glm::ivec2 g, std::vector<Cell>* cells, Patches* out);
  // A polygon of surface triangle `tri` clipped into the cells of a g grid from `origin`, each
  // `cell` in size, the outer cells open (a surface's grid, or a split cell's sub-grid).
  void clipInto(const Surface& s, const Poly2& poly, uint32_t tri, glm::dvec2 origin,
                glm::dvec2 cell, glm::ivec2 g, std::vector<Cell>* cells, Patches* out);
  // The piece's area, centroid and material (textures averaged over it) into `cell`.
  void add(const Surface& s, Piece piece, Cell* cell, Patches* out);
};

void CellClipper::add(const Surface& s, Piece piece, Cell* cell, Patches* out) {
  const Material& mat = level.materials[s.material];
  const double a = polygonArea(piece.poly);
  glm::dvec3 rho = rhoOf[s.material], emit = mat.emission;
  if (mat.reflectanceTexture.texture != kInvalidId)
    rho *= textureAverage(level, surfaces, s, piece, mat.reflectanceTexture);
  if (mat.emissionTexture.texture != kInvalidId)
    emit *= textureAverage(level, surfaces, s, piece, mat.emissionTexture);
  const glm::dvec3 clamped = glm::min(rho, glm::dvec3(settings.maxReflectance));
  if (clamped != rho && !warnedTextureClamp && mat.reflectanceTexture.texture != kInvalidId) {
    warnedTextureClamp = true;
    out->warnings.push_back(fmt::format("material '{}': textured reflectance above {} is clamped",
                                        mat.name, settings.maxReflectance));
  }
  cell->area += a;
  cell->centroidSum += a * polygonCentroid(piece.poly, a);
  cell->rhoSum += a * clamped;
  cell->emitSum += a * emit;
  cell->pieces.push_back(std::move(piece));
}

void CellClipper::clipInto(const Surface& s, const Poly2& poly, uint32_t tri, glm::dvec2 origin,
                           glm::dvec2 cell, glm::ivec2 g, std::vector<Cell>* cells, Patches* out) {
  const int nu = g.x, nv = g.y;
  const double cellArea = cell.x * cell.y;
  glm::dvec2 lo = poly[0], hi = poly[0];
  for (const glm::dvec2& v : poly) {
    lo = glm::min(lo, v);
    hi = glm::max(hi, v);
  }
  const int i0 = std::clamp(int(std::floor((lo.x - origin.x) / cell.x)), 0, nu - 1);
  const int i1 = std::clamp(int(std::floor((hi.x - origin.x) / cell.x)), 0, nu - 1);
  const int j0 = std::clamp(int(std::floor((lo.y - origin.y) / cell.y)), 0, nv - 1);
  const int j1 = std::clamp(int(std::floor((hi.y - origin.y) / cell.y)), 0, nv - 1);
  for (int j = j0; j <= j1; ++j)
    for (int i = i0; i <= i1; ++i) {
      // Outer cells extend to infinity so nothing is lost to rounding at the bounds.
      const double x0 = i == 0 ? -INFINITY : origin.x + i * cell.x;
      const double x1 = i == nu - 1 ? INFINITY : origin.x + (i + 1) * cell.x;
      const double y0 = j == 0 ? -INFINITY : origin.y + j * cell.y;
      const double y1 = j == nv - 1 ? INFINITY : origin.y + (j + 1) * cell.y;
      bufA = poly;
      clipToRect(bufA, {x0, y0}, {x1, y1}, bufB);
      if (bufA.size() < 3) continue;
      const double a = polygonArea(bufA);
      if (!(a > eps::kClipAreaFloor * cellArea)) continue;
      add(s, Piece{bufA, tri}, &(*cells)[size_t(j) * nu + i], out);
    }
}

void CellClipper::clip(const Surface& s, glm::ivec2 g, std::vector<Cell>* cells, Patches* out) {
  const glm::dvec2 ext = s.boundsMax - s.boundsMin;
  const glm::dvec2 cell(ext.x / g.x, ext.y / g.y);
  Poly2 tri(3);
  for (uint32_t t = s.firstTriangle; t < s.firstTriangle + s.triangleCount; ++t) {
    for (int k = 0; k < 3; ++k) tri[k] = s.toPlane(surfaces.corner(level, t, k));
    clipInto(s, tri, t, s.boundsMin, cell, g, cells, out);
  }
}

// Sliver merging: each cell below kSliverCellFraction of a full cell goes into its
// 4-neighbour with the most area (final targets only).
void mergeSlivers(glm::ivec2 g, double cellArea, std::vector<Cell>* cells, Patches* out) {
  const int nu = g.x, nv = g.y;
  auto at = [&](int i, int j) -> Cell& { return (*cells)[size_t(j) * nu + i]; };
  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      Cell& c = at(i, j);
      if (c.area <= 0.0 || c.area >= eps::kSliverCellFraction * cellArea) continue;
      int best = -1;
      double bestArea = c.area;
      const int di[4] = {1, -1, 0, 0}, dj[4] = {0, 0, 1, -1};
      for (int d = 0; d < 4; ++d) {
        const int ni = i + di[d], nj = j + dj[d];
        if (ni < 0 || nj < 0 || ni >= nu || nj >= nv) continue;
        const Cell& n = at(ni, nj);
        if (n.mergedInto >= 0 || n.area <= bestArea) continue;
        bestArea = n.area;
        best = nj * nu + ni;
      }
      if (best < 0) continue;  // an isolated sliver: it is the whole local surface
      Cell& target = (*cells)[best];
      target.absorbed = true;
      target.area += c.area;
      target.centroidSum += c.centroidSum;
      target.rhoSum += c.rhoSum;
      target.emitSum += c.emitSum;
      for (Piece& p : c.pieces) target.pieces.push_back(std::move(p));
      c.pieces.clear();
      c.area = 0.0;
      c.mergedInto = best;
      ++out->mergedSlivers;
    }
}

// One patch from a cell of surface sid whose rectangle is [lo, hi] (`cellArea` its area). A cell
// the surface covers completely is drawn as its rectangle: one polygon instead of two or more
// pieces, with corners computed from the grid alone, so neighbouring cells share bit-identical
// corners. "Completely": pieces adding up to the cell's area within 1e-9 (they cannot overlap: a
// surface's triangles tile it), and no sliver taken in (its pieces lie outside the rectangle).
PatchId emitPatch(SurfaceId sid, const Surface& s, const Cell& c, glm::dvec2 lo, glm::dvec2 hi,
                  double cellArea, uint8_t split, Patches* outp) {
  Patches& out = *outp;
  const PatchId id = PatchId(out.area.size());
  const bool full = c.mergedInto < 0 && !c.absorbed &&
                    std::abs(c.area - cellArea) <= eps::kFullCellRelative * cellArea &&
                    c.pieces.size() > 1;
  out.surface.push_back(sid);
  out.node.push_back(s.node);
  out.area.push_back(c.area);
  out.centroid.push_back(s.fromPlane(c.centroidSum / c.area));
  out.normal.push_back(s.normal);
  out.reflectance.push_back(c.rhoSum / c.area);
  out.emission.push_back(c.emitSum / c.area);
  out.split.push_back(split);
  if (full) {
    for (glm::dvec2 q : {lo, glm::dvec2(hi.x, lo.y), hi, glm::dvec2(lo.x, hi.y)})
      out.vertices.push_back(s.fromPlane(q));
    out.vertexOffsets.push_back(uint32_t(out.vertices.size()));
  } else {
    std::vector<Poly2> polys;
    for (const Piece& p : c.pieces) polys.push_back(p.poly);
    mergeConvexPieces(polys, eps::kFullCellRelative * std::max(hi.x - lo.x, hi.y - lo.y));
    out.mergedPieces += c.pieces.size() - polys.size();
    for (const Poly2& poly : polys) {
      for (const glm::dvec2& q : poly) out.vertices.push_back(s.fromPlane(q));
      out.vertexOffsets.push_back(uint32_t(out.vertices.size()));
    }
  }
  out.pieceOffsets.push_back(uint32_t(out.vertexOffsets.size() - 1));
  return id;
}

// The patch of each cell after sliver merging (a merged cell points at the patch it went into;
// a target may itself have been merged on later, so the chain is followed; it ends because
// each link gains area).
std::vector<PatchId> followMerges(const std::vector<Cell>& cells, const std::vector<PatchId>& own) {
  std::vector<PatchId> id(cells.size());
  for (size_t ci = 0; ci < cells.size(); ++ci) {
    size_t t = ci;
    while (cells[t].mergedInto >= 0) t = size_t(cells[t].mergedInto);
    id[ci] = own[t];
  }
  return id;
}

// A cell split `sp` x `sp` (error-driven refinement): its pieces clipped to the sub-rectangles
// (the outer sides open, as the pieces already lie in the cell), material averaged per
// sub-piece, slivers merged within the cell; the sub-cells' patches, row-major.
std::vector<PatchId> emitSplitCell(SurfaceId sid, const Surface& s, const Cell& c, glm::dvec2 lo,
                                   glm::dvec2 hi, int sp, CellClipper& clipper, Patches* out) {
  const glm::dvec2 sub = (hi - lo) / double(sp);
  const double subArea = sub.x * sub.y;
  std::vector<Cell> cells(size_t(sp) * sp);
  for (const Piece& piece : c.pieces)
    clipper.clipInto(s, piece.poly, piece.tri, lo, sub, {sp, sp}, &cells, out);
  mergeSlivers({sp, sp}, subArea, &cells, out);
  std::vector<PatchId> own(cells.size(), kInvalidPatch);
  for (int b = 0; b < sp; ++b)
    for (int a = 0; a < sp; ++a) {
      const Cell& sc = cells[size_t(b) * sp + a];
      if (sc.area <= 0.0) continue;
      const glm::dvec2 l(lo.x + a * sub.x, lo.y + b * sub.y);
      const glm::dvec2 h(a == sp - 1 ? hi.x : lo.x + (a + 1) * sub.x,
                         b == sp - 1 ? hi.y : lo.y + (b + 1) * sub.y);
      own[size_t(b) * sp + a] = emitPatch(sid, s, sc, l, h, subArea, uint8_t(sp), out);
    }
  return followMerges(cells, own);
}

// One patch per non-empty cell of surface sid (or sp x sp where `split` asks), then the cell ->
// patch map of its grid: with splits the grid is K times finer, K the largest split, and an
// unsplit cell's patch covers its K x K grid cells.
void appendPatches(SurfaceId sid, const Surface& s, glm::ivec2 g, const std::vector<Cell>& cells,
                   const std::vector<uint8_t>* split, CellClipper& clipper, Patches* outp) {
  Patches& out = *outp;
  const int nu = g.x, nv = g.y;
  const glm::dvec2 ext = s.boundsMax - s.boundsMin;
  const double cu = ext.x / nu, cv = ext.y / nv;
  const double cellArea = cu * cv;
  int K = 1;
  if (split)
    for (uint8_t k : *split) K = std::max(K, int(k));
  std::vector<PatchId> own(cells.size(), kInvalidPatch);
  std::vector<std::vector<PatchId>> subPatches(cells.size());
  for (size_t ci = 0; ci < cells.size(); ++ci) {
    const Cell& c = cells[ci];
    if (c.area <= 0.0) continue;
    const int i = int(ci % size_t(nu)), j = int(ci / size_t(nu));
    const glm::dvec2 lo(s.boundsMin.x + i * cu, s.boundsMin.y + j * cv);
    const glm::dvec2 hi(i == nu - 1 ? s.boundsMax.x : s.boundsMin.x + (i + 1) * cu,
                        j == nv - 1 ? s.boundsMax.y : s.boundsMin.y + (j + 1) * cv);
    // A cell that took in a sliver keeps its one patch: the sliver lies outside its rectangle.
    const int sp = split && !c.absorbed ? int((*split)[ci]) : 1;
    if (sp > 1)
      subPatches[ci] = emitSplitCell(sid, s, c, lo, hi, sp, clipper, &out);
    else
      own[ci] = emitPatch(sid, s, c, lo, hi, cellArea, 1, &out);
  }
  const std::vector<PatchId> coarse = followMerges(cells, own);
  const size_t base = out.cellPatch.size();
  out.cellPatch.resize(base + size_t(nu) * K * nv * K, kInvalidPatch);
  for (int fj = 0; fj < nv * K; ++fj)
    for (int fi = 0; fi < nu * K; ++fi) {
      const size_t ci = size_t(fj / K) * nu + fi / K;
      PatchId p = coarse[ci];
      if (!subPatches[ci].empty()) {
        const int sp = int(std::lround(std::sqrt(double(subPatches[ci].size()))));
        p = subPatches[ci][size_t((fj % K) * sp / K) * sp + (fi % K) * sp / K];
      }
      out.cellPatch[base + size_t(fj) * nu * K + fi] = p;
    }
  out.gridSize.push_back({nu * K, nv * K});
  out.gridFactor.push_back(uint8_t(K));
  out.cellOffsets.push_back(out.cellPatch.size());
  out.surfacePatchOffsets.push_back(uint32_t(out.area.size()));
}

}  // namespace

Patches buildPatches(const Level& level, const Surfaces& surfaces, const PatchSettings& settings) {
  Patches out;
  out.patchSize = settings.patchSize > 0.0 ? settings.patchSize
                                           : defaultPatchSize(surfaces, settings.patchesPerLevel);
  const double ps = out.patchSize;
  out.maxReflectance = settings.maxReflectance;
  const std::vector<glm::dvec3> rhoOf = materialReflectances(level, settings, &out);
  checkCellBudget(level, surfaces, ps);
  CellClipper clipper(level, surfaces, settings, rhoOf);
  for (SurfaceId sid = 0; sid < surfaces.surfaces.size(); ++sid) {
    const Surface& s = surfaces.surfaces[sid];
    const glm::ivec2 g = surfaceGrid(level, s, ps, &out);
    const glm::dvec2 ext = s.boundsMax - s.boundsMin;
    std::vector<Cell> cells(size_t(g.x) * g.y);
    clipper.clip(s, g, &cells, &out);
    mergeSlivers(g, (ext.x / g.x) * (ext.y / g.y), &cells, &out);
    const std::vector<uint8_t>* split =
        sid < settings.cellSplit.size() && !settings.cellSplit[sid].empty()
            ? &settings.cellSplit[sid]
            : nullptr;
    if (split && split->size() != cells.size())
      throw InvariantError(fmt::format("surface {}: {} cell splits for a grid of {} cells", sid,
                                       split->size(), cells.size()));
    appendPatches(sid, s, g, cells, split, clipper, &out);
  }
  out.sky.reserve(out.size());
  for (PatchId p = 0; p < out.size(); ++p)
    out.sky.push_back(level.materials[surfaces.surfaces[out.surface[p]].material].sky);
  return out;
}

Patches subsetPatches(const Patches& from, const std::vector<uint8_t>& keep,
                      std::vector<PatchId>* oldOf) {
  BAKER_CHECK_EQ(keep.size(), from.size());
  Patches to;
  std::vector<PatchId> newOf(from.size(), kInvalidPatch);
  oldOf->clear();
  for (PatchId p = 0; p < from.size(); ++p) {
    if (!keep[p]) continue;
    newOf[p] = PatchId(oldOf->size());
    oldOf->push_back(p);
    to.surface.push_back(from.surface[p]);
    to.node.push_back(from.node[p]);
    to.area.push_back(from.area[p]);
    to.centroid.push_back(from.centroid[p]);
    to.normal.push_back(from.normal[p]);
    to.reflectance.push_back(from.reflectance[p]);
    to.emission.push_back(from.emission[p]);
    to.sky.push_back(from.sky[p]);
    to.split.push_back(from.split[p]);
    for (uint32_t q = from.pieceOffsets[p]; q < from.pieceOffsets[p + 1]; ++q) {
      to.vertices.insert(to.vertices.end(), from.vertices.begin() + from.vertexOffsets[q],
                         from.vertices.begin() + from.vertexOffsets[q + 1]);
      to.vertexOffsets.push_back(uint32_t(to.vertices.size()));
    }
    to.pieceOffsets.push_back(uint32_t(to.vertexOffsets.size() - 1));
  }
  // Patches are stored surface by surface, so each surface's kept patches stay one range.
  const size_t surfaces = from.surfacePatchOffsets.size() - 1;
  for (size_t s = 0; s < surfaces; ++s) {
    uint32_t end = to.surfacePatchOffsets.back();
    for (PatchId p = from.surfacePatchOffsets[s]; p < from.surfacePatchOffsets[s + 1]; ++p)
      end += keep[p] ? 1 : 0;
    to.surfacePatchOffsets.push_back(end);
  }
  to.gridSize = from.gridSize;
  to.gridFactor = from.gridFactor;
  to.cellOffsets = from.cellOffsets;
  to.cellPatch.reserve(from.cellPatch.size());
  for (PatchId c : from.cellPatch)
    to.cellPatch.push_back(c == kInvalidPatch ? kInvalidPatch : newOf[c]);
  to.patchSize = from.patchSize;
  to.maxReflectance = from.maxReflectance;
  to.mergedSlivers = from.mergedSlivers;
  to.mergedPieces = from.mergedPieces;
  to.warnings = from.warnings;
  return to;
}

std::vector<glm::dvec3> exposedIndirect(const Patches& P, const std::vector<glm::dvec3>& H,
                                        const std::vector<glm::dvec3>& Hdirect,
                                        const std::vector<double>& share) {
  std::vector<glm::dvec3> indirect(P.size(), glm::dvec3(0.0));
  for (PatchId p = 0; p < P.size(); ++p) {
    const double exposed = share.empty() ? 1.0 : share[p];
    const glm::dvec3 h = glm::max(H[p] - Hdirect[p], glm::dvec3(0.0));
    indirect[p] = exposed > 0.0 ? h / std::min(1.0, exposed) : glm::dvec3(0.0);
  }
  return indirect;
}

PatchId patchAtPoint(const Surfaces& surfaces, const Patches& P, SurfaceId sid, glm::dvec2 q) {
  const Surface& s = surfaces.surfaces[sid];
  const glm::ivec2 g = P.gridSize[sid];
  const glm::dvec2 ext = s.boundsMax - s.boundsMin;
  const int a = std::clamp(int((q.x - s.boundsMin.x) / (ext.x / g.x)), 0, g.x - 1);
  const int b = std::clamp(int((q.y - s.boundsMin.y) / (ext.y / g.y)), 0, g.y - 1);
  return P.cellPatch[P.cellOffsets[sid] + size_t(b) * g.x + a];
}

}  // namespace baker
