// `baker reference` (reference_cmd.h).
#include "app/reference_cmd.h"

#include <fmt/format.h>

#include <chrono>
#include <filesystem>

#include "app/report.h"
#include "common/atomic_file.h"
#include "lightmap/lightmap.h"
#include "pipeline/pipeline.h"
#include "plan/plan.h"

namespace baker {

namespace {

// H per texel of a default bake's lightmaps, `perTexel` paths each from uniform points of the
// texel's part of its surface; the bake's own texels compared (fully covered texels whose
// reference is above 1e-3 of the mean: relative error median and 95th percentile, against the
// reference's own median relative standard error).
nlohmann::json referenceTexels(const PathTracer& pt, const ReferenceRun& run,
                               const RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  BakeSettings bs;
  bs.level = run.level;
  bs.wads = run.wads;
  bs.patch.maxReflectance = run.settings.maxReflectance;
  RunContext quiet = ctx;
  quiet.progress = {};
  quiet.warn = {};
  const BakeResult bake = runBakePipeline(bs, quiet);
  const Surfaces& S = bake.scene.surfaces;
  const Lightmaps& maps = bake.maps;
  struct Item {
    SurfaceId s;
    int i, j;
  };
  std::vector<Item> items;
  for (SurfaceId s = 0; s < maps.surfaces.size(); ++s) {
    const SurfaceLightmap& m = maps.surfaces[s];
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i)
        if (maps.coverage[m.firstTexel + uint64_t(j) * m.width + i] > 0.0f)
          items.push_back({s, i, j});
  }
  std::vector<Estimate> est(items.size());
  std::vector<uint64_t> rays(items.size(), 0);
  parallelFor(
      items.size(), ctx.threads,
      [&](size_t k, unsigned) {
        const Item& it = items[k];
        const Surface& f = S.surfaces[it.s];
        const SurfaceLightmap& m = maps.surfaces[it.s];
        const size_t t = m.firstTexel + uint64_t(it.j) * m.width + it.i;
        const bool full = maps.coverage[t] >= 1.0f;
        const glm::dvec2 a = m.origin + m.texelSize * glm::dvec2(it.i, it.j);
        est[k] = pt.traceArea(
            [&](double u1, double u2, glm::dvec3* x) {
              const glm::dvec2 q = a + m.texelSize * glm::dvec2(u1, u2);
              if (!full && !S.contains(bake.scene.level, it.s, q)) return false;
              *x = f.fromPlane(q);
              return true;
            },
            f.normal, run.texelSamples, run.settings.seed, (uint64_t(1) << 40) + t, &rays[k]);
      },
      ctx.phase("reference texels"));
  Lightmaps ref = maps, se = maps;
  std::fill(ref.H.begin(), ref.H.end(), glm::vec3(0.0f));
  std::fill(se.H.begin(), se.H.end(), glm::vec3(0.0f));
  double mean = 0.0;
  uint64_t allRays = 0;
  for (size_t k = 0; k < items.size(); ++k) {
    const SurfaceLightmap& m = maps.surfaces[items[k].s];
    const size_t t = m.firstTexel + uint64_t(items[k].j) * m.width + items[k].i;
    ref.H[t] = glm::vec3(est[k].mean);
    se.H[t] = glm::vec3(est[k].stderr_);
    mean += (est[k].mean.x + est[k].mean.y + est[k].mean.z) / double(items.size());
    allRays += rays[k];
  }
  std::vector<double> err, noise;
  for (size_t k = 0; k < items.size(); ++k) {
    const SurfaceLightmap& m = maps.surfaces[items[k].s];
    const size_t t = m.firstTexel + uint64_t(items[k].j) * m.width + items[k].i;
    const double r = est[k].mean.x + est[k].mean.y + est[k].mean.z;
    if (maps.coverage[t] < 1.0f || !(r > 1e-3 * mean)) continue;
    const glm::dvec3 h(maps.H[t]);
    err.push_back(std::abs(h.x + h.y + h.z - r) / r);
    noise.push_back(glm::length(est[k].stderr_) / r);
  }
  auto quantile = [](std::vector<double> v, double q) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, size_t(q * double(v.size())))];
  };
  nlohmann::json files = nlohmann::json::array();
  for (uint32_t p = 0; p < maps.pages; ++p) {
    const int h = maps.pageHeight[p];
    for (const auto& [name, lm] : {std::pair{fmt::format("reference_{}.exr", p), &ref},
                                   std::pair{fmt::format("reference_stderr_{}.exr", p), &se}}) {
      writeRgbImage((std::filesystem::path(run.outDir) / name).string(), maps.atlasSize, h,
                    atlasPage(*lm, p, false).data());
      files.push_back(name);
    }
  }
  return {
      {"texels", items.size()},
      {"paths_per_texel", run.texelSamples},
      {"rays", allRays},
      {"texel_size", maps.texelSize},
      {"pages", maps.pages},
      {"files", files},
      {"compared_texels", err.size()},
      {"bake_error_median", quantile(err, 0.5)},
      {"bake_error_p95", quantile(err, 0.95)},
      {"reference_stderr_median", quantile(noise, 0.5)},
      {"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()}};
}

}  // namespace

nlohmann::json runReference(const ReferenceRun& run, const RunContext& ctx) {
  const auto t0 = std::chrono::steady_clock::now();
  if (!run.outDir.empty()) std::filesystem::create_directories(run.outDir);
  PatchSettings ps;
  ps.maxReflectance = run.settings.maxReflectance;
  Scene scene = prepareScene(run.level, ps, run.wads);
  for (const std::string& w : scene.warnings) ctx.warning(w);
  const auto tp = std::chrono::steady_clock::now();
  const PathTracer tracer(scene.level, run.settings.maxReflectance);
  ReferenceResult r = tracer.traceNodesOrDefault(run.settings.samplesPerNode, run.settings.seed,
                                                 ctx.threads, ctx.phase("paths"));
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - tp).count();
  scene.timings.add("paths", r.seconds);
  nlohmann::json texels;
  if (!run.outDir.empty() && run.texelSamples > 0) {
    texels = referenceTexels(tracer, run, ctx);
    scene.timings.add("texels", texels["seconds"].get<double>());
  }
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
  if (!texels.is_null()) report["reference"]["lightmap"] = texels;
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
  if (ref.contains("lightmap")) {
    const auto& l = ref["lightmap"];
    out << fmt::format(
        "lightmap: {} texels, {} paths each; a default bake's texels against it: median error "
        "{:.3g}%, 95th percentile {:.3g}% (the reference's own median standard error {:.3g}%)\n",
        l["texels"].get<uint64_t>(), l["paths_per_texel"].get<uint64_t>(),
        100.0 * l["bake_error_median"].get<double>(), 100.0 * l["bake_error_p95"].get<double>(),
        100.0 * l["reference_stderr_median"].get<double>());
  }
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
