// The outside flood fill, leak paths and the relabelling of the solid BSP (seal.h).
//
// Portals are made as in portals.cpp (each node's face, clipped to its cell and to a box around
// the level, pushed down its front subtree and then each piece down its back subtree), but
// between every pair of leaves, whatever the builder's labels say. Coverage of a portal piece
// is computed by subtracting the surface polygons on its node's plane (CoplanarPiece, clipped
// to the node's cell by the builder) one by one: P \ Q for convex Q is the parts of P outside
// each of Q's edges in turn. Subtraction only shrinks pieces, so a residual piece thinner than
// the weld tolerance (twice its area over its perimeter, the width of a strip) is dropped as
// soon as it appears. Those cuts use the weld tolerance, not the tree's (coarser) plane
// thickness: Q's edges are triangle edges, exact to the weld, so an opening between the two
// widths is still an opening.
#include "bspray/seal.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>

#include "bspray/cells.h"
#include "common/numeric.h"
#include "level/solid_index.h"

namespace baker {
namespace {

using cells::leafId;
using cells::Poly;
using cells::polyArea;

struct Box2 {  // axis-aligned bounds in 3D, for quick rejection of coplanar pieces
  glm::dvec3 lo{1e300}, hi{-1e300};
  explicit Box2(const Poly& p) {
    for (const glm::dvec3& x : p) lo = glm::min(lo, x), hi = glm::max(hi, x);
  }
  bool overlaps(const Box2& o, double tol) const {
    return lo.x <= o.hi.x + tol && o.lo.x <= hi.x + tol && lo.y <= o.hi.y + tol &&
           o.lo.y <= hi.y + tol && lo.z <= o.hi.z + tol && o.lo.z <= hi.z + tol;
  }
};

// Q's edges as planes perpendicular to the node plane N, normals pointing out of Q.
void edgePlanes(const Poly& q, const glm::dvec3& N, std::vector<glm::dvec4>* out) {
  out->clear();
  const glm::dvec3 c = cells::polyCentroid(q);
  for (size_t k = 0; k < q.size(); ++k) {
    const glm::dvec3 &a = q[k], &b = q[(k + 1) % q.size()];
    glm::dvec3 e = glm::cross(b - a, N);
    const double len = glm::length(e);
    if (!(len > 0.0)) continue;
    e /= len;
    if (glm::dot(e, c - a) > 0.0) e = -e;
    out->push_back(glm::dvec4(e, glm::dot(e, a)));
  }
}

struct Portal {
  uint32_t a, b;  // front leaf, back leaf
  uint32_t node;  // whose plane it lies on
  glm::dvec3 centre;
  double covered;  // area of surface on it (either orientation)
  bool sealed;
};

struct Flood {
  const SolidBsp& t;
  const NodeFaces& onPlane;
  const Surfaces& surfaces;
  double minArea, crackWidth;
  std::vector<Portal> portals;
  std::vector<double> emptyVote, solidVote;  // per leaf: area of surface facing in / away

  bool opening(const Poly& p) const {
    const double a = polyArea(p);
    return a > minArea && 2.0 * a / std::max(cells::polyPerimeter(p), 1e-300) > crackWidth;
  }

  // Subtracts the node's coplanar pieces from `piece`; votes their overlap to the two leaves.
  void addPortal(size_t n, uint32_t lf, uint32_t lb, const Poly& piece) {
    const glm::dvec3 N(t.plane[n]);
    const Box2 pb(piece);
    std::vector<Poly> residual{piece}, next;
    std::vector<glm::dvec4> edges;
    Poly inside, out, in;
    double covered = 0.0;
    for (const CoplanarPiece& q : onPlane[n]) {
      if (q.v.size() < 3 || !Box2(q.v).overlaps(pb, t.epsilon)) continue;
      edgePlanes(q.v, N, &edges);
      // The overlap with the whole piece: the vote, whichever face covered it first.
      inside = piece;
      for (const glm::dvec4& e : edges) {
        cells::splitPoly(inside, e, crackWidth, &out, &in);
        inside.swap(in);
        if (inside.size() < 3) break;
      }
      const double overlap = inside.size() >= 3 ? polyArea(inside) : 0.0;
      if (overlap <= minArea) continue;
      covered += overlap;
      const bool facesFront = glm::dot(surfaces.surfaces[q.surface].normal, N) > 0.0;
      (facesFront ? emptyVote[lf] : emptyVote[lb]) += overlap;
      (facesFront ? solidVote[lb] : solidVote[lf]) += overlap;
      next.clear();
      for (Poly& r : residual) {
        for (const glm::dvec4& e : edges) {
          cells::splitPoly(r, e, crackWidth, &out, &in);
          if (out.size() >= 3 && opening(out)) next.push_back(out);
          r.swap(in);
          if (r.size() < 3) break;
        }
      }
      residual.swap(next);
      if (residual.empty()) break;
    }
    // An open portal's point is in its largest opening, so a leak path goes through the hole.
    const Poly* at = &piece;
    for (const Poly& r : residual)
      if (at == &piece || polyArea(r) > polyArea(*at)) at = &r;
    portals.push_back({lf, lb, uint32_t(n), cells::polyCentroid(*at), covered, residual.empty()});
  }
};

// Marks the leaves the faces of the box [lo, hi] touch (outside), with the centre of each
// touching piece: where a leak path gets out.
void seedBoxFaces(const SolidBsp& t, const glm::dvec3& lo, const glm::dvec3& hi, double minArea,
                  std::vector<uint8_t>* seed, std::vector<glm::dvec3>* exitAt) {
  const glm::dvec3 box[8] = {{lo.x, lo.y, lo.z}, {hi.x, lo.y, lo.z}, {hi.x, hi.y, lo.z},
                             {lo.x, hi.y, lo.z}, {lo.x, lo.y, hi.z}, {hi.x, lo.y, hi.z},
                             {hi.x, hi.y, hi.z}, {lo.x, hi.y, hi.z}};
  const int quads[6][4] = {{0, 3, 7, 4}, {1, 2, 6, 5}, {0, 1, 5, 4},
                           {3, 2, 6, 7}, {0, 1, 2, 3}, {4, 5, 6, 7}};
  const glm::dvec3 outward[6] = {{-1, 0, 0}, {1, 0, 0},  {0, -1, 0},
                                 {0, 1, 0},  {0, 0, -1}, {0, 0, 1}};
  for (int k = 0; k < 6; ++k)
    cells::descend(t, 0, -1, true,
                   {box[quads[k][0]], box[quads[k][1]], box[quads[k][2]], box[quads[k][3]]},
                   outward[k], [&](uint32_t leaf, bool, const Poly& piece) {
                     if (leaf < seed->size() && polyArea(piece) > minArea && !(*seed)[leaf]) {
                       (*seed)[leaf] = 1;
                       (*exitAt)[leaf] = cells::polyCentroid(piece);
                     }
                   });
}

// The fewest-portal path through unsealed portals from leaf `start` (point `at`) to a seeded
// leaf (breadth first), as qbsp's leak file: at, each portal's opening, the exit.
LeakPath shortestLeak(const std::vector<Portal>& portals, const std::vector<uint8_t>& seed,
                      const std::vector<glm::dvec3>& exitAt, uint32_t start, const glm::dvec3& at,
                      const std::string& source) {
  const size_t ids = seed.size();
  std::vector<std::vector<std::pair<uint32_t, uint32_t>>> next(ids);  // (leaf, portal)
  for (uint32_t k = 0; k < portals.size(); ++k)
    if (!portals[k].sealed) {
      next[portals[k].a].push_back({portals[k].b, k});
      next[portals[k].b].push_back({portals[k].a, k});
    }
  std::vector<int64_t> via(ids, -1);  // portal that first reached a leaf
  std::vector<uint8_t> seen(ids, 0);
  std::deque<uint32_t> queue{start};
  seen[start] = 1;
  while (!queue.empty() && !seed[queue.front()]) {
    const uint32_t l = queue.front();
    queue.pop_front();
    for (const auto& [m, k] : next[l])
      if (!seen[m]) {
        seen[m] = 1;
        via[m] = k;
        queue.push_back(m);
      }
  }
  const uint32_t end = queue.empty() ? start : queue.front();
  LeakPath leak{source, at, exitAt[end], {}};
  for (uint32_t l = end; via[l] >= 0;) {
    const Portal& p = portals[size_t(via[l])];
    leak.path.push_back(p.centre);
    l = p.a == l ? p.b : p.a;
  }
  leak.path.push_back(at);
  std::reverse(leak.path.begin(), leak.path.end());
  leak.path.push_back(leak.to);
  return leak;
}

// The leaf a point is in (on a plane: front, the builder's rule).
uint32_t leafAt(const SolidBsp& t, const glm::dvec3& p) {
  int32_t n = 0, parent = -1;
  bool front = true;
  while (n >= 0) {
    parent = n;
    front = cells::signedDistance(t.plane[n], p) >= 0.0;
    n = front ? t.front[n] : t.back[n];
  }
  return leafId(parent, front);
}

std::string point(const glm::dvec3& p) {
  return fmt::format("[{:.6g}, {:.6g}, {:.6g}]", p.x, p.y, p.z);
}

}  // namespace

std::string Seal::describe() const {
  if (leak)
    return fmt::format(
        "the level leaks: '{}' at {} reaches the outside of the level's bounds through {} "
        "portals, getting out at {} (leak.pts)",
        leak->source, point(leak->from), leak->path.size() - 2, point(leak->to));
  if (!sealed)
    return "no empty space is enclosed: the flood from outside the level reaches every cell";
  const std::string counts = fmt::format(
      "{} BSP leaves, {} portals, {} covered by surfaces; {} enclosed region{} of empty space",
      leaves, portals, sealedPortals, emptyRegions, emptyRegions == 1 ? "" : "s");
  if (!exact)
    return fmt::format(
        "sealed ({}), but the surface at {} has empty space on both sides (zero thickness), and "
        "no labelling of solid BSP cells blocks rays through it",
        counts, point(*thinSurfaceAt));
  return "sealed: the flood fill from outside reaches no light (" + counts + ")";
}

Seal sealSolidBsp(SolidBsp* tree, const NodeFaces& onPlane, const Level& level,
                  const Surfaces& surfaces, const std::vector<SealSource>& sources) {
  const auto t0 = std::chrono::steady_clock::now();
  SolidBsp& t = *tree;
  Seal s;
  const size_t nodes = t.plane.size(), ids = 2 * nodes;
  const double L = std::max(level.size(), eps::kTinyPositive);
  Flood f{t,
          onPlane,
          surfaces,
          eps::kPortalAreaRelative * L * L,
          std::max(surfaces.stats.weldTolerance, eps::kTinyPositive),
          {},
          std::vector<double>(ids, 0.0),
          std::vector<double>(ids, 0.0)};
  std::vector<uint8_t> isLeaf(ids, 0);
  for (size_t n = 0; n < nodes; ++n) {
    isLeaf[leafId(int32_t(n), true)] = t.front[n] < 0;
    isLeaf[leafId(int32_t(n), false)] = t.back[n] < 0;
  }
  s.leaves = uint64_t(std::count(isLeaf.begin(), isLeaf.end(), 1));

  // The box the flood starts from: the level's bounds and a margin, so every leaf touching it
  // holds no geometry on its outer side.
  const double margin = 0.01 * L + 10.0 * t.offset;
  const glm::dvec3 lo = level.boundsMin - margin, hi = level.boundsMax + margin;
  const glm::dvec4 boxPlanes[6] = {{1, 0, 0, lo.x},   {-1, 0, 0, -hi.x}, {0, 1, 0, lo.y},
                                   {0, -1, 0, -hi.y}, {0, 0, 1, lo.z},   {0, 0, -1, -hi.z}};
  const cells::Parents up(t);
  const glm::dvec3 centre = 0.5 * (level.boundsMin + level.boundsMax);
  Poly keep, drop;
  for (size_t n = 0; n < nodes && !surfaces.surfaces.empty(); ++n) {
    Poly face = cells::nodeFace(t, up, n, centre, 100.0 * L);
    for (const glm::dvec4& b : boxPlanes) {
      if (face.size() < 3) break;
      cells::splitPoly(face, b, t.epsilon, &keep, &drop);
      face.swap(keep);
    }
    if (face.size() < 3 || polyArea(face) <= f.minArea) continue;
    const glm::dvec3 N(t.plane[n]);
    cells::descend(t, t.front[n], int32_t(n), true, std::move(face), N,
                   [&](uint32_t lf, bool, const Poly& piece) {
                     cells::descend(t, t.back[n], int32_t(n), false, piece, -N,
                                    [&](uint32_t lb, bool, const Poly& across) {
                                      if (polyArea(across) > f.minArea)
                                        f.addPortal(n, lf, lb, across);
                                    });
                   });
  }
  s.portals = f.portals.size();

  // Leaves on the box's faces are outside; each keeps the point where a path gets out.
  std::vector<uint8_t> seed(ids, 0);
  std::vector<glm::dvec3> exitAt(ids, glm::dvec3(0.0));
  seedBoxFaces(t, lo, hi, f.minArea, &seed, &exitAt);

  cells::UnionFind regions(ids);
  for (const Portal& p : f.portals) {
    if (p.sealed)
      ++s.sealedPortals;
    else
      regions.unite(p.a, p.b);
  }
  std::vector<uint8_t> outside(ids, 0);
  std::vector<double> inVote(ids, 0.0), awayVote(ids, 0.0);
  for (uint32_t l = 0; l < ids; ++l) {
    if (!isLeaf[l]) continue;
    const uint32_t r = regions.find(l);
    if (seed[l]) outside[r] = 1;
    inVote[r] += f.emptyVote[l];
    awayVote[r] += f.solidVote[l];
  }
  // Where the level knows its solids (a map's brushes), a region is solid when points just
  // inside its leaves' portals lie in a brush, by count; the faces' votes only otherwise.
  if (!level.solids.empty()) {
    const SolidIndex solids(level.solids);
    std::fill(inVote.begin(), inVote.end(), 0.0);
    std::fill(awayVote.begin(), awayVote.end(), 0.0);
    const double step = 4.0 * t.epsilon;
    for (const Portal& p : f.portals)
      for (const auto& [leaf, side] : {std::pair{p.a, 1.0}, std::pair{p.b, -1.0}}) {
        const glm::dvec3 x = p.centre + side * step * glm::dvec3(t.plane[p.node]);
        (solids.contains(x) ? awayVote : inVote)[regions.find(leaf)] += 1.0;
      }
  }
  std::vector<uint8_t> empty(ids, 0);  // per leaf, from its region
  for (uint32_t l = 0; l < ids; ++l) {
    if (!isLeaf[l]) continue;
    const uint32_t r = regions.find(l);
    empty[l] = !outside[r] && inVote[r] > awayVote[r];
    s.outsideLeaves += outside[r];
    s.emptyLeaves += empty[l];
    if (regions.find(l) == l) {
      ++s.regions;
      s.emptyRegions += empty[l];
    }
  }

  // A source in an outside leaf: the fewest-portal path from it to the box (breadth first).
  for (const SealSource& src : sources) {
    const glm::dvec3 at = src.position + 2.0 * t.offset * src.normal;
    const uint32_t start = leafAt(t, at);
    if (!outside[regions.find(start)] || s.leak) continue;
    s.leak = shortestLeak(f.portals, seed, exitAt, start, at, src.name);
  }
  s.sealed = !s.leak && s.emptyRegions > 0;
  s.outsideLeaf.assign(ids, 0);
  for (uint32_t l = 0; l < ids; ++l) s.outsideLeaf[l] = isLeaf[l] && outside[regions.find(l)];

  // Exact when no surface lies between two empty cells.
  s.exact = s.sealed;
  for (const Portal& p : f.portals)
    if (p.covered > f.minArea && empty[p.a] && empty[p.b]) {
      s.exact = false;
      s.thinSurfaceAt = p.centre;
      break;
    }

  t.stats.emptyLeaves = t.stats.solidLeaves = 0;
  for (size_t n = 0; n < nodes; ++n)
    for (bool front : {true, false}) {
      int32_t& child = front ? t.front[n] : t.back[n];
      if (child >= 0) continue;
      child = empty[leafId(int32_t(n), front)] ? kEmptyLeaf : kSolidLeaf;
      ++(child == kEmptyLeaf ? t.stats.emptyLeaves : t.stats.solidLeaves);
    }
  s.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

bool Seal::outsideAt(const SolidBsp& tree, const glm::dvec3& p) const {
  const uint32_t l = leafAt(tree, p);
  return l < outsideLeaf.size() && outsideLeaf[l];
}

OutsideFill fillOutside(Level* level, const Surfaces& surfaces,
                        const std::vector<SealSource>& sources) {
  OutsideFill out;
  SealedBsp b = buildSealedBsp(*level, surfaces, sources);
  out.seal = std::move(b.seal);
  if (!out.seal.sealed) return out;
  const size_t n = level->triangleCount();
  std::vector<uint8_t> drop(n, 0);
  for (const Surface& f : surfaces.surfaces)
    for (uint32_t t = f.firstTriangle; t < f.firstTriangle + f.triangleCount; ++t) {
      const glm::dvec3 c = (surfaces.corner(*level, t, 0) + surfaces.corner(*level, t, 1) +
                            surfaces.corner(*level, t, 2)) /
                           3.0;
      // Only the void sees its front; and its back is no room (a face turned away from the
      // space it closes, which map editors allow) or it would leave that room open.
      const glm::dvec3 front = c + 2.0 * b.tree.offset * f.normal;
      const glm::dvec3 back = c - 2.0 * b.tree.offset * f.normal;
      if (!out.seal.outsideAt(b.tree, front)) continue;
      if (!out.seal.outsideAt(b.tree, back) && !b.tree.solidAt(back)) {
        ++out.keptTurnedAway;
        continue;
      }
      drop[surfaces.triangles[t].levelTriangle] = 1;
    }
  size_t keep = 0;
  for (size_t t = 0; t < n; ++t) {
    if (drop[t]) continue;
    for (int k = 0; k < 3; ++k) {
      level->cornerPosition[3 * keep + k] = level->cornerPosition[3 * t + k];
      for (auto& uv : level->cornerUV)
        if (!uv.empty()) uv[3 * keep + k] = uv[3 * t + k];
    }
    level->triangleNode[keep] = level->triangleNode[t];
    level->triangleMaterial[keep] = level->triangleMaterial[t];
    ++keep;
  }
  out.removedTriangles = n - keep;
  level->cornerPosition.resize(3 * keep);
  for (auto& uv : level->cornerUV)
    if (!uv.empty()) uv.resize(3 * keep);
  level->triangleNode.resize(keep);
  level->triangleMaterial.resize(keep);
  level->updateBounds();
  return out;
}

SealedBsp buildSealedBsp(const Level& level, const Surfaces& surfaces,
                         const std::vector<SealSource>& sources) {
  NodeFaces onPlane;
  SealedBsp out{buildSolidBsp(level, surfaces, {}, &onPlane), {}};
  out.seal = sealSolidBsp(&out.tree, onPlane, level, surfaces, sources);
  return out;
}

}  // namespace baker
