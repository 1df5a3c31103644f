// A leak path as files (issue 13): qbsp's pointfile, and a glTF line any viewer draws over the
// level.
//
// Needs: a LeakPath (seal.h). Gives: leak.pts (one "x y z" a line, from the light to the outside,
// as qbsp writes it for editors to load) and leak.gltf (one LINE_STRIP node, red, unlit, in the
// level's units and axes).
#pragma once
#include <string>
#include <vector>

#include "bspray/seal.h"

namespace baker {

std::string leakPointfile(const LeakPath& leak);
std::string leakGltf(const LeakPath& leak);
// Writes both into dir (each to a temporary name, then renamed); returns their names.
std::vector<std::string> writeLeakFiles(const LeakPath& leak, const std::string& dir);

}  // namespace baker
