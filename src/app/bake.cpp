// The bake and compare commands: the pipeline, then report.json (SPEC.md) written beside its
// files, and the text summaries.
#include "app/bake.h"

#include <fmt/format.h>

#include <chrono>
#include <filesystem>

#include "app/plot.h"
#include "app/report.h"
#include "common/atomic_file.h"

namespace baker {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void writeReport(const std::string& outDir, const nlohmann::json& report) {
  writeFileAtomic((std::filesystem::path(outDir) / "report.json").string(), report.dump(2) + "\n");
}

}  // namespace

nlohmann::json runBake(const BakeSettings& s, const RunContext& ctx) {
  BakeResult result = runBakePipeline(s, ctx);
  nlohmann::json report = bakeReportJson(result, s, ctx.threads);
  if (s.output.outDir.empty()) return report;
  // Written twice on purpose: the first write is timed, the second puts that time in the file.
  const auto t0 = Clock::now();
  writeReport(s.output.outDir, report);
  const double seconds = since(t0);
  result.scene.timings.add("write", seconds);
  report["timings_s"] = timingsJson(result.scene.timings, result.seconds + seconds);
  writeReport(s.output.outDir, report);
  return report;
}

nlohmann::json runCompare(const BakeSettings& s, const RunContext& ctx) {
  const CompareResult result = runComparePipeline(s, ctx);
  const nlohmann::json report = compareReportJson(result, s, ctx.threads);
  if (!s.output.outDir.empty()) {
    writeReport(s.output.outDir, report);
    writeFileAtomic((std::filesystem::path(s.output.outDir) / "convergence.svg").string(),
                    convergenceSvg(report));
  }
  return report;
}

void printBakeSummary(const nlohmann::json& r, std::ostream& out) {
  const auto& sv = r["solver"];
  const bool prog = sv["method"] == "progressive";
  out << fmt::format("{}: {} patches, {} {} iterations, {} ({} {:.3g})\n",
                     r["scene"]["file"].get<std::string>(), r["scene"]["patches"].get<size_t>(),
                     sv["iterations"].get<uint64_t>(), sv["method"].get<std::string>(),
                     sv["converged"].get<bool>() ? "converged" : "NOT converged",
                     prog ? "unshot fraction" : "residual",
                     sv[prog ? "unshot_fraction" : "residual"].get<double>());
  const auto& e = r["energy"];
  out << fmt::format(
      "energy: emitted {:.4g}, absorbed {:.4g}, escaped {:.4g} (sum of channels)\n",
      e["emitted"][0].get<double>() + e["emitted"][1].get<double>() + e["emitted"][2].get<double>(),
      e["absorbed"][0].get<double>() + e["absorbed"][1].get<double>() +
          e["absorbed"][2].get<double>(),
      e["escaped"][0].get<double>() + e["escaped"][1].get<double>() +
          e["escaped"][2].get<double>());
  out << fmt::format("{:<24} {:>28} {:>28}\n", "node", "irradiance H (r g b)",
                     "radiosity B (r g b)");
  // At most kRows nodes on the terminal (a real level has hundreds); report.json has them all.
  constexpr size_t kRows = 24;
  size_t shown = 0, total = 0;
  for (const auto& n : r["nodes"]) {
    if (!n.contains("irradiance")) continue;
    if (++total > kRows) continue;
    ++shown;
    auto v = [](const nlohmann::json& a) {
      return fmt::format("{:8.4g} {:8.4g} {:8.4g}", a[0].get<double>(), a[1].get<double>(),
                         a[2].get<double>());
    };
    out << fmt::format("{:<24} {:>28} {:>28}\n", n["name"].get<std::string>(), v(n["irradiance"]),
                       v(n["radiosity"]));
  }
  if (total > shown)
    out << fmt::format("... and {} more nodes (all of them in report.json, or with --json)\n",
                       total - shown);
  if (r["plan"].contains("refinement") && !r["plan"]["refinement"]["refined"].empty())
    out << "refinement: " << r["plan"]["refinement"]["reason"].get<std::string>() << "\n";
  if (r.contains("lightmaps")) {
    const auto& l = r["lightmaps"];
    out << fmt::format(
        "lightmaps: {} texels of {:.3g} units ({} covered, {} of them inside solids and filled "
        "from their neighbours) on {} atlas page(s) of {} wide, fill {:.0f}%, {} shadow rays\n",
        l["texels"].get<uint64_t>(), l["texel_size"].get<double>(),
        l["covered_texels"].get<uint64_t>(), l.value("hidden_texels", uint64_t(0)),
        l["pages"].get<int>(), l["atlas_size"].get<int>(), 100.0 * l["fill"].get<double>(),
        l["shadow_rays"].get<uint64_t>());
    out << "direct light: " << r["plan"]["lightmap_split"]["reason"].get<std::string>() << "\n";
    if (l.value("gather_records", uint64_t(0)) > 0)
      out << fmt::format(
          "final gather: {} records of {} rays, {} passes, correct the texels' indirect light "
          "(--gather-rays 0: the patches' field alone)\n",
          l["gather_records"].get<uint64_t>(), l["gather_rays_per_record"].get<uint32_t>(),
          r["settings"]["gather_passes"].get<int>());
    const auto& seams = l["seams"];
    if (seams["points"].get<uint64_t>() > 0)
      out << fmt::format(
          "seams: {} edges shared at a crease under {:g} degrees ({} with a wall on them left "
          "out), H jumps across them by median {:.2g}%, 95th percentile {:.2g}%, largest {:.2g}% "
          "(between {} and {})\n",
          seams["edges"].get<uint64_t>(), seams["angle_limit_deg"].get<double>(),
          seams["separated_edges"].get<uint64_t>(), 100.0 * seams["median_jump"].get<double>(),
          100.0 * seams["p95_jump"].get<double>(), 100.0 * seams["max_jump"].get<double>(),
          seams["worst"]["nodes"][0].get<std::string>(),
          seams["worst"]["nodes"][1].get<std::string>());
  }
  if (r["plan"].contains("shadows") && r["plan"]["shadows"].contains("method") &&
      r["plan"]["shadows"]["method"] != "none")
    out << "shadows: " << r["plan"]["shadows"]["method"].get<std::string>() << ": "
        << r["plan"]["shadows"]["reason"].get<std::string>() << "\n";
  if (r["plan"].contains("leak")) {
    const auto& l = r["plan"]["leak"];
    out << fmt::format(
        "leak: from {} at [{:.6g}, {:.6g}, {:.6g}], out at [{:.6g}, {:.6g}, {:.6g}]{}\n",
        l["source"].get<std::string>(), l["from"][0].get<double>(), l["from"][1].get<double>(),
        l["from"][2].get<double>(), l["to"][0].get<double>(), l["to"][1].get<double>(),
        l["to"][2].get<double>(), l.contains("files") ? " (leak.pts, leak.gltf)" : "");
  }
  for (const auto& k : r["plan"]["skipped"])
    out << "skipped " << k["name"].get<std::string>() << ": " << k["reason"].get<std::string>()
        << "\n";
  std::string times;
  for (const auto& [k, v] : r["timings_s"].items())
    times += fmt::format(" {} {:.3f}", k, v.get<double>());
  out << "time (s):" << times << "\n";
}

void printCompareSummary(const nlohmann::json& r, std::ostream& out) {
  const auto& c = r["compare"];
  out << fmt::format("{}: {} patches; form factors {:.3f} s ({:.1f} MB)\n",
                     r["scene"]["file"].get<std::string>(), r["scene"]["patches"].get<size_t>(),
                     c["formfactor_time_s"].get<double>(), c["matrix_bytes"].get<double>() / 1e6);
  for (const char* k : {"progressive", "gauss_seidel", "hierarchical"}) {
    const auto& s = c[k];
    const bool prog = std::string(k) == "progressive";
    out << fmt::format("  {:<13} {:>7} iterations in {:.4f} s, {} ({} {:.3g})\n", k,
                       s["iterations"].get<uint64_t>(), s["time_s"].get<double>(),
                       s["converged"].get<bool>() ? "converged" : "NOT converged",
                       prog ? "unshot" : "residual",
                       s[prog ? "unshot_fraction" : "residual"].get<double>());
  }
  out << fmt::format(
      "  per-patch relative difference of B from gauss-seidel: progressive max "
      "{:.3g}, mean {:.3g}; hierarchical ({} links, {:.3f} s of them) max {:.3g}, "
      "mean {:.3g}\n",
      c["max_rel_diff"].get<double>(), c["mean_rel_diff"].get<double>(),
      c["hierarchical"]["links"].get<uint64_t>(), c["hierarchical"]["link_time_s"].get<double>(),
      c["hierarchical"]["max_rel_diff"].get<double>(),
      c["hierarchical"]["mean_rel_diff"].get<double>());
  out << fmt::format("{:<24} {:>28} {:>28} {:>28}\n", "node", "B progressive (r g b)",
                     "B gauss-seidel (r g b)", "B hierarchical (r g b)");
  const auto& pn = c["progressive"]["nodes"];
  const auto& gn = c["gauss_seidel"]["nodes"];
  const auto& hn = c["hierarchical"]["nodes"];
  for (size_t i = 0; i < pn.size(); ++i) {
    if (!pn[i].contains("radiosity")) continue;
    auto v = [](const nlohmann::json& a) {
      return fmt::format("{:8.4g} {:8.4g} {:8.4g}", a[0].get<double>(), a[1].get<double>(),
                         a[2].get<double>());
    };
    out << fmt::format("{:<24} {:>28} {:>28} {:>28}\n", pn[i]["name"].get<std::string>(),
                       v(pn[i]["radiosity"]), v(gn[i]["radiosity"]), v(hn[i]["radiosity"]));
  }
}

}  // namespace baker
