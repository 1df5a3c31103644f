// Portals between the solid BSP's empty leaves, and the flood fill from the light sources
// (portals.h).
//
// Portals: for every node, a square on its plane far larger than the level is clipped to the
// node's cell (the half-spaces of its ancestors), then pushed down the front subtree and each
// piece that lands in an empty leaf down the back subtree. Every piece of positive area that ends
// in an empty leaf on both sides is a portal between those two leaves. Each pair of touching
// leaves meets across exactly one node's plane (their lowest common ancestor's), so every
// adjacency is found.
// Pushing polygons down the tree: bspray/cells.h.
#include "bspray/portals.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>

#include "bspray/cells.h"
#include "common/numeric.h"

namespace baker {
namespace {

using cells::descend;
using cells::leafId;
using cells::Poly;
using cells::polyArea;
using cells::signedDistance;
using cells::UnionFind;

// The empty leaves a point lies in or within `tol` of (both sides of every plane that close).
void pointLeaves(const SolidBsp& t, const glm::dvec3& x, double tol, std::vector<uint32_t>* out) {
  struct Item {
    int32_t node, parent;
    bool front;
  };
  std::vector<Item> stack{{0, -1, true}};
  while (!stack.empty()) {
    const Item it = stack.back();
    stack.pop_back();
    if (it.node < 0) {
      if (it.node == kEmptyLeaf) out->push_back(leafId(it.parent, it.front));
      continue;
    }
    const double d = signedDistance(t.plane[it.node], x);
    if (d >= -tol) stack.push_back({t.front[it.node], it.node, true});
    if (d <= tol) stack.push_back({t.back[it.node], it.node, false});
  }
}

}  // namespace

Reachability findReachable(const Level& level, const Patches& P, const SolidBsp& t,
                           const std::vector<LightPoint>& lights) {
  const auto t0 = std::chrono::steady_clock::now();
  Reachability r;
  r.reachable.assign(P.size(), 1);
  auto done = [&]() -> Reachability {
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return r;
  };
  for (const LightPoint& l : lights)
    if (l.atInfinity) {
      r.reason = fmt::format(
          "the directional light '{}' shines from outside the level, where the BSP separates "
          "nothing",
          l.name);
      return done();
    }
  if (t.plane.empty()) {
    r.reason = "the BSP is empty";
    return done();
  }
  const size_t nodes = t.plane.size();
  UnionFind regions(2 * nodes);
  std::vector<uint8_t> isEmpty(2 * nodes, 0);
  for (size_t n = 0; n < nodes; ++n) {
    if (t.front[n] == kEmptyLeaf) isEmpty[leafId(int32_t(n), true)] = 1;
    if (t.back[n] == kEmptyLeaf) isEmpty[leafId(int32_t(n), false)] = 1;
  }
  r.emptyLeaves = std::accumulate(isEmpty.begin(), isEmpty.end(), uint64_t(0));

  const cells::Parents up(t);
  const double L = std::max(level.size(), eps::kTinyPositive);
  // Pieces smaller than this are rounding (a gap of 1e-5 L squared would pass a form factor of
  // order 1e-10; a welded closed level has no real opening that small).
  const double minArea = eps::kPortalAreaRelative * L * L;
  const glm::dvec3 centre = 0.5 * (level.boundsMin + level.boundsMax);
  for (size_t n = 0; n < nodes; ++n) {
    const glm::dvec3 N(t.plane[n]);
    // A square of half-side 100 L centred on the level: the cell's face for any cell that
    // matters (every patch and light is within L / 2 of the centre).
    Poly poly = cells::nodeFace(t, up, n, centre, 100.0 * L);
    if (poly.size() < 3 || polyArea(poly) <= minArea) continue;
    descend(t, t.front[n], int32_t(n), true, std::move(poly), N,
            [&](uint32_t lf, bool solid, const Poly& piece) {
              if (solid) return;
              descend(t, t.back[n], int32_t(n), false, piece, -N,
                      [&](uint32_t lb, bool solidB, const Poly& across) {
                        if (solidB || polyArea(across) <= minArea) return;
                        regions.unite(lf, lb);
                        ++r.portals;
                      });
            });
  }

  // Each patch's front: the empty leaves its pieces face.
  std::vector<std::vector<uint32_t>> faces(P.size());
  for (PatchId p = 0; p < P.size(); ++p)
    for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q) {
      Poly piece(P.vertices.begin() + P.vertexOffsets[q],
                 P.vertices.begin() + P.vertexOffsets[q + 1]);
      descend(t, 0, -1, true, std::move(piece), P.normal[p],
              [&](uint32_t leaf, bool solid, const Poly&) {
                if (!solid) faces[p].push_back(leaf);
              });
    }

  std::vector<uint8_t> lit(2 * nodes, 0);
  for (PatchId p = 0; p < P.size(); ++p) {
    if (P.emission[p] == glm::dvec3(0.0)) continue;
    if (faces[p].empty()) {
      r.reason = fmt::format(
          "an emitting patch at [{:.6g}, {:.6g}, {:.6g}] faces only solid space in the BSP",
          P.centroid[p].x, P.centroid[p].y, P.centroid[p].z);
      return done();
    }
    for (uint32_t leaf : faces[p]) lit[regions.find(leaf)] = 1;
  }
  std::vector<uint32_t> near;
  auto regionsOf = [&](const std::vector<uint32_t>& leaves) {
    std::vector<uint32_t> ids;
    for (uint32_t leaf : leaves) ids.push_back(regions.find(leaf));
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
    return ids;
  };
  for (const LightPoint& l : lights) {
    near.clear();
    pointLeaves(t, l.position, std::max(t.epsilon, t.offset), &near);
    for (uint32_t leaf : near) lit[regions.find(leaf)] = 1;
    r.lightRegions.push_back(regionsOf(near));
  }
  r.patchRegions.resize(P.size());
  for (PatchId p = 0; p < P.size(); ++p) r.patchRegions[p] = regionsOf(faces[p]);
  for (uint32_t leaf = 0; leaf < 2 * nodes; ++leaf)
    if (isEmpty[leaf] && regions.find(leaf) == leaf) {
      ++r.regions;
      r.litRegions += lit[leaf];
    }
  // A patch facing no empty leaf at all (inside solid space, where the BSP and the level
  // disagree) is kept: the rule only skips what it can prove dark.
  for (PatchId p = 0; p < P.size(); ++p) {
    bool reach = faces[p].empty();
    for (uint32_t leaf : faces[p]) reach = reach || lit[regions.find(leaf)];
    r.reachable[p] = reach;
    if (!reach) {
      ++r.unreachablePatches;
      r.unreachableArea += P.area[p];
    }
  }
  r.decided = true;
  r.reason = fmt::format(
      "{} region{} of empty space ({} empty BSP leaves, {} portals), {} holding a light source",
      r.regions, r.regions == 1 ? "" : "s", r.emptyLeaves, r.portals, r.litRegions);
  return done();
}

bool mayShareRegion(const std::vector<uint32_t>& a, const std::vector<uint32_t>& b) {
  if (a.empty() || b.empty()) return true;
  for (size_t i = 0, j = 0; i < a.size() && j < b.size();) {
    if (a[i] == b[j]) return true;
    (a[i] < b[j]) ? ++i : ++j;
  }
  return false;
}

std::vector<uint8_t> darkSurfaces(const Patches& P, const Reachability& r) {
  std::vector<uint8_t> dark(P.surfacePatchOffsets.size() - 1, 0);
  for (size_t f = 0; f + 1 < P.surfacePatchOffsets.size(); ++f) {
    bool none = P.surfacePatchOffsets[f] < P.surfacePatchOffsets[f + 1];
    for (PatchId p = P.surfacePatchOffsets[f]; p < P.surfacePatchOffsets[f + 1] && none; ++p)
      none = !r.reachable[p];
    dark[f] = none;
  }
  return dark;
}

std::vector<std::vector<uint32_t>> surfaceRegions(const Patches& P, const Reachability& r) {
  std::vector<std::vector<uint32_t>> out(P.surfacePatchOffsets.size() - 1);
  if (r.patchRegions.size() != P.size()) return out;
  for (size_t f = 0; f < out.size(); ++f) {
    std::vector<uint32_t>& ids = out[f];
    for (PatchId p = P.surfacePatchOffsets[f]; p < P.surfacePatchOffsets[f + 1]; ++p) {
      if (r.patchRegions[p].empty()) {  // unknown: the surface bounds nothing
        ids.clear();
        break;
      }
      ids.insert(ids.end(), r.patchRegions[p].begin(), r.patchRegions[p].end());
    }
    std::sort(ids.begin(), ids.end());
    ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  }
  return out;
}

}  // namespace baker
