// Quake .map levels (issue 14): the text format id's editors and TrenchBroom write, standard and
// Valve 220 faces, read into the same Level as glTF.
//
// A map is a list of entities, each a list of "key" "value" pairs and brushes; a brush is the
// intersection of the half-spaces behind its face planes (each plane given by three points,
// wound so that the normal, (p0 - p1) x (p2 - p1), points out of the brush: qbsp's
// PlaneFromPoints). The reader turns every brush into convex polygons by clipping each face's
// plane against the others in double precision (coordinates within kMapSnap of an integer are
// snapped, as map compilers do), removes the face parts inside other solid brushes of the world
// or of the face's own entity (qbsp's CSG of faces; ties between coplanar faces resolved by brush
// order), and makes
// one node per texture for the world and one per brush entity. Quake is z up; the Level is y up
// (x, z, -y), in Quake's units. Faces that only the void outside the map can see are removed
// later, by the seal flood (bspray/seal.h: fillOutside), once surfaces exist.
//
// Needs: the .map text, the WAD2 files it names (level/wad.h). Gives: Level (triangles, nodes,
// materials by texture, light entities as PunctualLight with ericw-tools' falloff, the camera at
// info_player_start) and the map's counts in LoadStats.
#pragma once
#include <glm/glm.hpp>
#include <string>
#include <utility>
#include <vector>

#include "level/level.h"

namespace baker {

struct MapFace {
  glm::dvec3 points[3]{};
  std::string texture;
  bool valve = false;                 // Valve 220: explicit texture axes
  glm::dvec4 axisU{0.0}, axisV{0.0};  // Valve 220: (axis, offset)
  double offset[2]{0.0, 0.0}, rotation = 0.0, scale[2]{1.0, 1.0};
  int line = 0;
};

struct MapBrush {
  std::vector<MapFace> faces;
  int line = 0;
};

struct MapEntity {
  std::vector<std::pair<std::string, std::string>> keys;
  std::vector<MapBrush> brushes;
  int line = 0;
  // The value of `key`, or nullptr (the last one wins when a key repeats, as in Quake).
  const std::string* find(const std::string& key) const;
  std::string get(const std::string& key, const std::string& otherwise = "") const;
};

// The syntax only: InputError(path, "line N: ...") on anything malformed.
std::vector<MapEntity> parseQuakeMap(const std::string& text, const std::string& path);

struct MapOptions {
  std::vector<std::string> wads;  // --wad: used instead of the worldspawn's `wad` key
};

Level loadQuakeMap(const std::string& path, const MapOptions& options = {});
Level loadQuakeMapFromMemory(const std::string& name, const std::string& text,
                             const std::string& baseDir, const MapOptions& options = {});

}  // namespace baker
