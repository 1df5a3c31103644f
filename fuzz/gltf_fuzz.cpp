// Fuzz target for the level loader and the two stages after it: any byte string must either
// load, group and subdivide, or raise InputError / ComputeError. Anything else (a crash, a
// sanitizer report, another exception type) is a bug.
#include <cstddef>
#include <cstdint>

#include "common/error.h"
#include "level/level.h"
#include "patch/patch.h"
#include "surface/surface.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    baker::Level level = baker::loadLevelFromMemory("fuzz.gltf", data, size, "/nonexistent");
    if (level.triangleCount() > 20000) return 0;  // keep each run fast
    baker::Surfaces surfaces = baker::buildSurfaces(level);
    baker::PatchSettings ps;
    baker::buildPatches(level, surfaces, ps);
  } catch (const baker::BakerError&) {
  }
  return 0;
}
