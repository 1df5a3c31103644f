// Which patches light can reach, from the solid BSP's portals (issue 7: "surfaces no light can
// reach are not lit").
//
// The empty leaves of a solid BSP are convex cells of empty space; two of them touch across a
// portal, the part of a node's plane inside that node's cell where an empty leaf lies on each
// side (the portal step of Quake's qbsp and vis; Teller & Sequin 1991, "Visibility
// preprocessing for interactive walkthroughs", section 3). Light travels through empty space
// only, so whatever any number of bounces can carry stays inside one connected set of empty
// cells (a region). A region that holds no emitter's front side and no light is dark in every
// solution: its patches' B and H are exactly zero (B = E + rho H with E = 0 and nothing
// arriving). This is a conservative bound: a connected region is kept whole even where nothing
// inside it is actually visible from the light.
//
// Needs: Level (lights, bounds), Patches (pieces, normals, emission), a SolidBsp built from the
// same geometry. Gives: per patch, whether light can reach it, and the region counts.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "bspray/bsp.h"
#include "bspray/occluder.h"
#include "level/level.h"
#include "patch/patch.h"

namespace baker {

struct Reachability {
  bool decided = false;  // false: the BSP could not say (reason); treat every patch as reachable
  std::string reason;
  uint64_t emptyLeaves = 0, portals = 0, regions = 0, litRegions = 0;
  uint64_t unreachablePatches = 0;
  double unreachableArea = 0.0;
  std::vector<uint8_t> reachable;  // per patch: 1 = some region it faces holds a light source
  // Per patch and per punctual light: the regions it faces or lies in (sorted ids; empty when not
  // decided, or for a patch facing no empty leaf: unknown, so it bounds nothing).
  std::vector<std::vector<uint32_t>> patchRegions, lightRegions;
  double seconds = 0.0;
};

// True when two region lists share a region, or either is empty (unknown): whether a light
// source there could see a point here at all.
bool mayShareRegion(const std::vector<uint32_t>& a, const std::vector<uint32_t>& b);

// Flood fill over the portals of `bsp` from the empty cells in front of every emitting patch and
// around every point or spot light. Not decided (everything reachable) when a directional light
// shines (it comes from outside the level's bounds, where the BSP does not separate regions) or
// when an emitting patch faces only solid space (the BSP and the level disagree there).
Reachability findReachable(const Level& level, const Patches& patches, const SolidBsp& bsp,
                           const std::vector<LightPoint>& lights);

// Per surface: 1 when none of its patches is reachable (its texels need no light at all).
std::vector<uint8_t> darkSurfaces(const Patches& patches, const Reachability& r);
// Per surface: the union of its patches' regions, empty (unknown) if any patch's is unknown.
std::vector<std::vector<uint32_t>> surfaceRegions(const Patches& patches, const Reachability& r);

}  // namespace baker
