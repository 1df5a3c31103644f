// The front of the pipeline as the commands use it: load -> surfaces -> patches, timed per
// phase, plus the summaries every command reports (SPEC.md `scene`, `nodes`, `plan`).
#pragma once
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "bspray/occluder.h"
#include "bspray/portals.h"
#include "level/level.h"
#include "patch/patch.h"
#include "surface/surface.h"

namespace baker {

struct PhaseTimer {
  std::map<std::string, double> seconds;  // SPEC.md timings_s
  void add(const std::string& phase, double s) { seconds[phase] += s; }
  nlohmann::json json() const;
};

struct Scene {
  Level level;
  Surfaces surfaces;
  Patches patches;
  PhaseTimer timings;
  std::vector<std::string> warnings;  // level's, then patches'
};

Scene prepareScene(const std::string& path, const PatchSettings& settings);

// SPEC.md `scene` object (and a few more keys: bounds, nodes, cameras, degenerate counts).
nlohmann::json sceneJson(const Scene& scene);
// Per node: name, triangles, surfaces, patches, area, and area-weighted emission/reflectance.
nlohmann::json nodesJson(const Scene& scene);
// The effects the scene calls for and the ones skipped, each with a reason. With
// `reachability`, also whether some surfaces no light can reach (planReachability, building the
// solid BSP of a closed level); bake passes false and adds what it did itself.
nlohmann::json planJson(const Scene& scene, bool reachability = true);

// Issue 7's rule "surfaces no light can reach are not lit": plan.reachability, and *out filled
// where it ran. `occluder`: the bake's shadow structure (its solid BSP is used), or null to build
// the BSP here when the level is closed and `shadows` allows one.
nlohmann::json planReachability(const Scene& scene, const std::string& shadows,
                                const Occluder* occluder, Reachability* out);
// The plan.skipped entry for patches left out by a reachability check.
nlohmann::json unreachableSkip(const Scene& scene, const Reachability& r);
// Smallest, median and largest patch area.
nlohmann::json patchAreaJson(const Patches& patches);

// `baker info`: the text report, or with `asJson` the JSON object.
void printInfo(const Scene& scene, bool asJson, std::ostream& out);

}  // namespace baker

namespace baker {
struct FormFactorSettings;
struct FormFactorMatrix;
// `baker formfactors`: the node matrix (SPEC.md `formfactors`) as a table or JSON.
void printFormFactors(const Scene& scene, const FormFactorSettings& settings,
                      const FormFactorMatrix& m, bool asJson, std::ostream& out);
}  // namespace baker
