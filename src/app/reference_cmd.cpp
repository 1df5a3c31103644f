// `baker reference` (reference_cmd.h).
#include "app/reference_cmd.h"

#include <fmt/format.h>

#include <chrono>
#include <filesystem>

#include "app/report.h"
#include "common/atomic_file.h"
#include "plan/plan.h"

namespace baker {

nlohmann::json runReference(const ReferenceRun& run, const RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!run.outDir.empty()) std::filesystem::create_directories(run.outDir);
  PatchSettings ps;
  ps.maxReflectance = run.settings.maxReflectance;
  Scene scene = prepareScene(run.level, ps, run.wads);
  for (const std::string& w : scene.warnings) ctx.warning(w);
  const ReferenceResult r = traceReference(scene.level, run.settings, ctx);
  scene.timings.add("paths", r.seconds);
  nlohmann::json nodes = nlohmann::json::array();
  for (size_t k = 0; k < r.nodes.size(); ++k) {
    const NodeReference& n = r.nodes[k];
    if (n.samples == 0) continue;
    nodes.push_back({{"name", scene.level.nodes[k].name},
                     {"area", n.area},
                     {"emission", vec3Json(n.emission)},
                     {"reflectance", vec3Json(n.reflectance)},
                     {"irradiance", vec3Json(n.irradiance.mean)},
                     {"radiosity", vec3Json(n.radiosity.mean)},
                     {"irradiance_stderr", vec3Json(n.irradiance.stderr_)},
                     {"radiosity_stderr", vec3Json(n.radiosity.stderr_)},
                     {"samples", n.samples}});
  }
  const double total = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json report = {
      {"reference",
       {{"method",
         "path tracing: cosine-weighted sampling, next-event estimation of emitters and punctual "
         "lights, MIS (power heuristic), Russian roulette; no clamping"},
        {"samples_per_node", r.nodes.empty() ? 0 : r.paths / std::max<size_t>(1, nodes.size())},
        {"seed", run.settings.seed},
        {"paths", r.paths},
        {"rays", r.rays},
        {"seconds", r.seconds},
        {"threads", resolveThreads(ctx.threads)},
        {"max_reflectance", run.settings.maxReflectance}}},
      {"scene", sceneJson(scene)},
      {"nodes", nodes},
      {"timings_s", timingsJson(scene.timings, total)},
      {"warnings", scene.warnings}};
  if (!run.outDir.empty())
    writeFileAtomic((std::filesystem::path(run.outDir) / "reference.json").string(),
                    report.dump(2) + "\n");
  return report;
}

void printReferenceSummary(const nlohmann::json& r, std::ostream& out) {
  const auto& ref = r["reference"];
  out << fmt::format("{}: {} paths ({} per node), {} rays, seed {}, {:.2f} s on {} threads\n",
                     r["scene"]["file"].get<std::string>(), ref["paths"].get<uint64_t>(),
                     ref["samples_per_node"].get<uint64_t>(), ref["rays"].get<uint64_t>(),
                     ref["seed"].get<uint64_t>(), ref["seconds"].get<double>(),
                     ref["threads"].get<unsigned>());
  out << fmt::format("{:<24} {:>30} {:>30} {:>9}\n", "node", "irradiance H (rgb)",
                     "radiosity B (rgb)", "max rel se");
  for (const auto& n : r["nodes"]) {
    const auto& H = n["irradiance"];
    const auto& B = n["radiosity"];
    const auto& se = n["radiosity_stderr"];
    double worst = 0.0;
    for (int c = 0; c < 3; ++c)
      if (B[c].get<double>() > 0.0)
        worst = std::max(worst, se[c].get<double>() / B[c].get<double>());
    out << fmt::format("{:<24} {:>9.4g} {:>9.4g} {:>9.4g}  {:>9.4g} {:>9.4g} {:>9.4g} {:>8.3f}%\n",
                       n["name"].get<std::string>(), H[0].get<double>(), H[1].get<double>(),
                       H[2].get<double>(), B[0].get<double>(), B[1].get<double>(),
                       B[2].get<double>(), 100.0 * worst);
  }
}

}  // namespace baker
