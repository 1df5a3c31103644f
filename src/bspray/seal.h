// Is the level sealed, and where does light get out if not: closedness decided the way map
// compilers decide it (qbsp's outside flood fill, "FloodEntities" / "FillOutside"; the idea is
// in Quake's qbsp outside.c and every tool after it), not by counting edges.
//
// The solid BSP built from the surfaces' planes cuts space into convex cells (leaves). Two
// leaves meet across a portal: part of a node's plane. A portal is sealed where the surfaces
// lying on that plane cover it (the union of their triangles, so T-junctions, coplanar
// overlaps and faces split anywhere all cover); what is left uncovered is an opening unless it
// is thinner than the weld tolerance (a crack the surface stage would have closed). Flooding
// from a box around the level's bounds through the unsealed portals finds the outside; a light
// or an emitter's front in an outside leaf is a leak, and the shortest portal path from it to
// the box is where light gets out (qbsp's pointfile).
//
// Every other connected set of leaves (a region) is empty or solid by the faces that seal it:
// the area of surface facing into it against the area facing away (a room's walls face in, a
// block's faces face out of the block). The tree's leaves are relabelled from that, so BSP
// shadows need no welded mesh: a ray is blocked exactly where it crosses a sealing surface.
// Where a surface has empty space on both sides (a zero-thickness panel in a room), no labelling
// of cells can block rays through it: the BSP is then not exact, and the plan uses Embree.
//
// Needs: Level (bounds), Surfaces, the light points and emitter points. Gives: the relabelled
// tree, Seal (sealed, exact, leak path, counts, reasons).
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

#include "bspray/bsp.h"

namespace baker {

// Where light could come from, as the flood sees it: a punctual light's position, or an
// emitting patch's centre and normal (the flood looks two ray offsets in front of it).
struct SealSource {
  std::string name;
  glm::dvec3 position{0.0};
  glm::dvec3 normal{0.0};  // zero for a point light
};

struct LeakPath {
  std::string source;            // the light's or emitting node's name
  glm::dvec3 from{0.0};          // the source's position
  glm::dvec3 to{0.0};            // where the path reaches the box around the level
  std::vector<glm::dvec3> path;  // from, the centre of each portal crossed, to
};

struct Seal {
  bool sealed = false;  // no source lies in outside space (and some empty space is enclosed)
  bool exact = false;   // every sealing surface has solid space behind it: BSP rays are exact
  std::optional<LeakPath> leak;
  std::optional<glm::dvec3> thinSurfaceAt;  // a surface with empty space on both sides
  uint64_t leaves = 0, portals = 0, sealedPortals = 0, outsideLeaves = 0, emptyLeaves = 0;
  uint64_t regions = 0, emptyRegions = 0;
  double seconds = 0.0;
  std::vector<uint8_t>
      outsideLeaf;  // per leaf id (2 node + side): the flood from outside got there
  // Whether the point lies in a cell the flood from outside reached.
  bool outsideAt(const SolidBsp& tree, const glm::dvec3& p) const;
  // One sentence for the plan: sealed, or where it leaks, or why the BSP is not exact.
  std::string describe() const;
};

// Floods `tree` (built with onPlane recorded) and relabels its leaves: outside and solid regions
// solid, the rest empty. The tree's stats count the new leaves.
Seal sealSolidBsp(SolidBsp* tree, const NodeFaces& onPlane, const Level& level,
                  const Surfaces& surfaces, const std::vector<SealSource>& sources);

// Map compilers' outside fill (qbsp's FillOutside): on a sealed level, the triangles whose front
// faces a cell the outside flood reached (the outer faces of a Quake map's hull brushes, which
// only the void sees) are removed from the level, except those with an enclosed empty cell
// behind them (faces turned away from the room they close). On a leaking level nothing is removed
// and the leak is returned, as qbsp bakes a leaking map whole.
struct OutsideFill {
  uint64_t removedTriangles = 0;
  uint64_t keptTurnedAway = 0;  // facing the void with a room behind: kept, or the room would open
  Seal seal;
};
OutsideFill fillOutside(Level* level, const Surfaces& surfaces,
                        const std::vector<SealSource>& sources);

// Both steps: the tree from the surfaces' planes, then the flood.
struct SealedBsp {
  SolidBsp tree;
  Seal seal;
};
SealedBsp buildSealedBsp(const Level& level, const Surfaces& surfaces,
                         const std::vector<SealSource>& sources);

}  // namespace baker
