// report.json and every --json (SPEC.md "report.json"): made here, and only here, from the
// pipeline's typed results.
#pragma once
#include <nlohmann/json.hpp>

#include "pipeline/pipeline.h"

namespace baker {

nlohmann::json vec3Json(const glm::dvec3& v);
// SPEC.md timings_s: the phases and their sum as `total` (or `total` as given when >= 0).
nlohmann::json timingsJson(const PhaseTimer& timer, double total = -1.0);
// SPEC.md `scene` object (and a few more keys: bounds, nodes, cameras, degenerate counts).
nlohmann::json sceneJson(const Scene& scene);
// Per node with triangles: name, triangles, surfaces, patches, area, area-weighted emission and
// reflectance; with a solution also irradiance and radiosity (SPEC.md `nodes`).
nlohmann::json nodesJson(const Scene& scene, const Radiosity* solution = nullptr);
// SPEC.md `plan`: effects, skipped, shadows, reachability, lightmap_split.
nlohmann::json planJson(const BakePlan& plan);
nlohmann::json settingsJson(const BakeSettings& settings, const Scene& scene, unsigned threads);
nlohmann::json solverJson(const Radiosity& r);
nlohmann::json energyJson(const Energy& e);
// Smallest, median and largest patch area.
nlohmann::json patchAreaJson(const Patches& patches);

// The whole report.json of a bake / compare.
nlohmann::json bakeReportJson(const BakeResult& result, const BakeSettings& settings,
                              unsigned threads);
nlohmann::json compareReportJson(const CompareResult& result, const BakeSettings& settings,
                                 unsigned threads);

}  // namespace baker
