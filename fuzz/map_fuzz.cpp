// Fuzz target for the Quake .map reader and the stages after it: any text must either load
// (brushes, CSG, outside fill by the seal flood), group and subdivide, or raise InputError /
// ComputeError. Anything else (a crash, a sanitizer report, another exception type) is a bug.
#include <cstddef>
#include <cstdint>
#include <string>

#include "bspray/seal.h"
#include "common/error.h"
#include "level/quake_map.h"
#include "patch/patch.h"
#include "surface/surface.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    const std::string text(reinterpret_cast<const char*>(data), size);
    baker::Level level = baker::loadQuakeMapFromMemory("fuzz.map", text, "/nonexistent");
    if (level.triangleCount() > 20000) return 0;  // keep each run fast
    baker::Surfaces surfaces = baker::buildSurfaces(level);
    baker::fillOutside(&level, surfaces, {});
    baker::PatchSettings ps;
    baker::buildPatches(level, baker::buildSurfaces(level), ps);
  } catch (const baker::BakerError&) {
  }
  return 0;
}
