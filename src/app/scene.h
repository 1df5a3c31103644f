// The front of the pipeline as the commands use it: load -> surfaces -> patches, timed per
// phase, plus the summaries every command reports (SPEC.md `scene`, `nodes`, `plan`).
#pragma once
#include <map>
#include <string>

#include <nlohmann/json.hpp>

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
// The effects the scene calls for and the ones skipped, each with a reason.
nlohmann::json planJson(const Scene& scene);
// Smallest, median and largest patch area.
nlohmann::json patchAreaJson(const Patches& patches);

// `baker info`: the text report, or with `asJson` the JSON object.
void printInfo(const Scene& scene, bool asJson, std::ostream& out);

}  // namespace baker

namespace baker {
struct FormFactorSettings;
struct FormFactorMatrix;
// `baker formfactors`: the node matrix (SPEC.md `formfactors`) as a table or JSON.
void printFormFactors(const Scene& scene, const FormFactorSettings& settings, const FormFactorMatrix& m,
                      bool asJson, std::ostream& out);
}  // namespace baker
