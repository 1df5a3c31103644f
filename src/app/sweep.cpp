// `baker sweep`: what accuracy costs in time. Every combination of the --vary axes is baked in
// memory; errors are measured against the finest combination, for node radiosities and for
// lightmap texels at probe points fixed in each surface's frame (so lightmaps of different
// texel sizes compare at the same places, by bilinear lookup as a renderer would sample them).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "app/bake.h"
#include "app/plot.h"
#include "app/report.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numeric.h"
#include "reference/pathtrace.h"

namespace baker {
namespace {

struct AxisInfo {
  const char* name;
  bool finerIsLarger;
};
constexpr AxisInfo kAxes[] = {
    {"hemicube-res", true},    {"patch-size", false},      {"tolerance", false},
    {"texel-size", false},     {"supersample", true},      {"samples", true},
    {"emitter-points", true},  {"refine", true},           {"refine-threshold", false},
    {"sampled-rows", false},   {"sampled-row-rays", true}, {"gather-rays", true},
    {"gather-spacing", false}, {"gather-passes", true}};

constexpr double kNodeErrorFloor = eps::kErrorFloor;

const AxisInfo* findAxis(const std::string& name) {
  for (const AxisInfo& a : kAxes)
    if (name == a.name) return &a;
  return nullptr;
}

// H at surface point q (surface frame) by bilinear lookup between texel centres, as a GPU samples
// a lightmap with linear filtering (padding texels hold dilated values, so edges are covered).
glm::dvec3 lookup(const Lightmaps& m, SurfaceId s, glm::dvec2 q) {
  const SurfaceLightmap& l = m.surfaces[s];
  const glm::dvec2 t = (q - l.origin) / l.texelSize - 0.5;
  const int i0 = std::clamp(int(std::floor(t.x)), 0, l.width - 1),
            j0 = std::clamp(int(std::floor(t.y)), 0, l.height - 1);
  const int i1 = std::min(i0 + 1, l.width - 1), j1 = std::min(j0 + 1, l.height - 1);
  const double fx = std::clamp(t.x - i0, 0.0, 1.0), fy = std::clamp(t.y - j0, 0.0, 1.0);
  auto at = [&](int i, int j) { return glm::dvec3(m.H[l.firstTexel + uint64_t(j) * l.width + i]); };
  return (1 - fy) * ((1 - fx) * at(i0, j0) + fx * at(i1, j0)) +
         fy * ((1 - fx) * at(i0, j1) + fx * at(i1, j1));
}

struct Probe {
  SurfaceId surface;
  glm::dvec2 q;
};

// 5 x 5 points over each surface's bounds, kept where the reference texel under them is wholly
// inside the surface (a probe at a surface's edge would measure the border, not the light).
std::vector<Probe> makeProbes(const BakeResult& ref) {
  std::vector<Probe> probes;
  for (SurfaceId s = 0; s < ref.scene.surfaces.surfaces.size(); ++s) {
    const Surface& f = ref.scene.surfaces.surfaces[s];
    const SurfaceLightmap& l = ref.maps.surfaces[s];
    for (int a = 0; a < 5; ++a)
      for (int b = 0; b < 5; ++b) {
        const glm::dvec2 q =
            f.boundsMin + (f.boundsMax - f.boundsMin) * glm::dvec2((a + 0.5) / 5, (b + 0.5) / 5);
        const glm::ivec2 t = glm::ivec2(glm::floor((q - l.origin) / l.texelSize));
        if (t.x < 0 || t.y < 0 || t.x >= l.width || t.y >= l.height) continue;
        if (ref.maps.coverage[l.firstTexel + uint64_t(t.y) * l.width + t.x] >= 1.0f)
          probes.push_back({s, q});
      }
  }
  return probes;
}

// The truth a sweep measures against: node B (and which nodes count: those with area, not
// emitting) and H at the probes (channel sums), from the finest run or the path tracer.
struct Truth {
  std::vector<glm::dvec3> nodeB;
  std::vector<uint8_t> counts;  // per node: has area in the reference and does not emit
  std::vector<double> probe;
  std::vector<double> probeStderr;  // the path tracer's, per probe (empty for the finest run)
  std::string name;
  double nodeStderrMax = 0.0, probeStderrMedian = 0.0;  // the path tracer's own noise
};

// Node B error of one run against the truth: relative, with a floor of 1e-3 of the brightest
// counted node's B, so a node that is all but black (pandora has some at 1e-7) does not turn
// rounding into 1e4 %. Returns (max, mean).
std::pair<double, double> nodeError(const BakeResult& run, const Truth& truth) {
  const std::vector<NodeSolution> a = nodeSolutions(run.scene, run.solution);
  double maxB = 0.0;
  for (size_t n = 0; n < truth.nodeB.size(); ++n)
    if (truth.counts[n])
      for (int c = 0; c < 3; ++c) maxB = std::max(maxB, truth.nodeB[n][c]);
  double nodeMax = 0.0, nodeSum = 0.0;
  int count = 0;
  for (size_t n = 0; n < a.size() && n < truth.nodeB.size(); ++n) {
    if (!(a[n].area > 0) || !truth.counts[n]) continue;
    for (int c = 0; c < 3; ++c) {
      const double e =
          std::abs(a[n].radiosity[c] - truth.nodeB[n][c]) /
          std::max(std::abs(truth.nodeB[n][c]), kNodeErrorFloor * maxB + eps::kTinyPositive);
      nodeMax = std::max(nodeMax, e);
      nodeSum += e;
      ++count;
    }
  }
  return {nodeMax, count ? nodeSum / count : 0.0};
}

// Which nodes emit, from the patches.
std::vector<uint8_t> emittingNodes(const BakeResult& r) {
  std::vector<uint8_t> emitting(r.scene.level.nodes.size(), 0);
  for (PatchId p = 0; p < r.scene.patches.size(); ++p)
    if (r.scene.patches.emission[p] != glm::dvec3(0.0)) emitting[r.scene.patches.node[p]] = 1;
  return emitting;
}

// The finest run as the truth.
Truth finestTruth(const BakeResult& ref, const std::vector<Probe>& probes,
                  const std::string& settings) {
  Truth t;
  t.name = "the finest combination: " + settings;
  const std::vector<NodeSolution> b = nodeSolutions(ref.scene, ref.solution);
  const std::vector<uint8_t> emitting = emittingNodes(ref);
  for (size_t n = 0; n < b.size(); ++n) {
    t.nodeB.push_back(b[n].radiosity);
    t.counts.push_back(b[n].area > 0 && !emitting[n]);
  }
  for (const Probe& p : probes) {
    const glm::dvec3 h = lookup(ref.maps, p.surface, p.q);
    t.probe.push_back(h.x + h.y + h.z);
  }
  return t;
}

// The path tracer as the truth: nodes to its default 0.1% standard error (or `samples` paths
// each), probes from `samples` paths each (65536 when 0).
Truth pathTracedTruth(const BakeResult& ref, const std::vector<Probe>& probes,
                      const BakeSettings& base, uint64_t samples, const RunContext& ctx) {
  Truth t;
  const PathTracer tracer(ref.scene.level, base.patch.maxReflectance);
  const uint64_t seed = 1;
  const ReferenceResult r =
      tracer.traceNodesOrDefault(samples, seed, ctx.threads, ctx.phase("reference paths"));
  const std::vector<uint8_t> emitting = emittingNodes(ref);
  for (size_t n = 0; n < r.nodes.size(); ++n) {
    const NodeReference& nr = r.nodes[n];
    t.nodeB.push_back(nr.radiosity.mean);
    t.counts.push_back(nr.samples > 0 && !emitting[n]);
    if (t.counts.back())
      for (int c = 0; c < 3; ++c)
        if (nr.radiosity.mean[c] > 0.0)
          t.nodeStderrMax =
              std::max(t.nodeStderrMax, nr.radiosity.stderr_[c] / nr.radiosity.mean[c]);
  }
  std::vector<ReferencePoint> points;
  for (const Probe& p : probes) {
    const Surface& f = ref.scene.surfaces.surfaces[p.surface];
    points.push_back({f.fromPlane(p.q), f.normal});
  }
  const std::vector<Estimate> H = tracer.tracePoints(points, samples ? samples : 65536, seed,
                                                     ctx.threads, ctx.phase("reference probes"));
  std::vector<double> rel;
  for (const Estimate& e : H) {
    const double sum = e.mean.x + e.mean.y + e.mean.z;
    t.probe.push_back(sum);
    const glm::dvec3& se = e.stderr_;
    t.probeStderr.push_back(std::sqrt(glm::dot(se, se)));  // channels independent-ish
    if (sum > 0.0) rel.push_back(t.probeStderr.back() / sum);
  }
  if (!rel.empty()) {
    std::nth_element(rel.begin(), rel.begin() + long(rel.size() / 2), rel.end());
    t.probeStderrMedian = rel[rel.size() / 2];
  }
  t.name =
      fmt::format("the path tracer (node B standard error at most {:.3g}%, probe H median {:.3g}%)",
                  100.0 * t.nodeStderrMax, 100.0 * t.probeStderrMedian);
  return t;
}

// Texels: channel sums at the probes, relative with a floor of 1e-3 of the mean (so a probe deep
// in a shadow does not dominate by dividing by almost nothing). Probes the reference leaves unlit
// (below that floor) are left out: they lie where nothing can see (the floor under a block), and
// the patch interpolation puts arbitrary light there. The worst few are listed with where they
// are, so a user sees where the error concentrates (contact, corners, penumbrae).
void texelError(const BakeResult& r, const std::vector<Probe>& probes, const Truth& truth,
                nlohmann::json* run) {
  const Lightmaps& maps = r.maps;
  const std::vector<double>& refProbe = truth.probe;
  double probeMean = 0.0;
  for (double v : refProbe) probeMean += v / double(refProbe.size());
  double sq = 0.0, mx = 0.0;
  std::vector<std::pair<double, size_t>> errors;  // (error, probe)
  for (size_t p = 0; p < probes.size(); ++p) {
    const glm::dvec3 h = lookup(maps, probes[p].surface, probes[p].q);
    const double e = std::abs(h.x + h.y + h.z - refProbe[p]) /
                     std::max(refProbe[p], kNodeErrorFloor * probeMean + eps::kTinyPositive);
    if (refProbe[p] < kNodeErrorFloor * probeMean) continue;  // unlit in the reference: hidden
    sq += e * e;
    mx = std::max(mx, e);
    errors.push_back({e, p});
  }
  const size_t used = errors.size();
  (*run)["texel_error_rms"] = used ? std::sqrt(sq / double(used)) : 0.0;
  (*run)["texel_error_max"] = mx;
  // The median is what most of a lightmap shows; RMS and max are led by the few probes near
  // contact shadows, where patch-grid interpolation of the indirect light is coarsest.
  std::sort(errors.begin(), errors.end());
  (*run)["texel_error_median"] = errors.empty() ? 0.0 : errors[errors.size() / 2].first;
  (*run)["texel_error_p95"] = errors.empty() ? 0.0 : errors[(errors.size() * 95) / 100].first;
  (*run)["texels"] = maps.H.size();
  nlohmann::json worst = nlohmann::json::array();
  for (size_t k = 0; k < std::min<size_t>(used, 20); ++k) {
    const auto [e, p] = errors[used - 1 - k];
    const Surface& f = r.scene.surfaces.surfaces[probes[p].surface];
    const glm::dvec3 x = f.fromPlane(probes[p].q), h = lookup(maps, probes[p].surface, probes[p].q);
    nlohmann::json w = {{"surface", probes[p].surface}, {"node", r.scene.level.nodes[f.node].name},
                        {"point", {x.x, x.y, x.z}},     {"reference", refProbe[p]},
                        {"baked", h.x + h.y + h.z},     {"error", e}};
    if (p < truth.probeStderr.size()) w["reference_stderr"] = truth.probeStderr[p];
    worst.push_back(w);
  }
  (*run)["worst_probes"] = worst;
}

// Every combination, first axis slowest; values checked before any work.
std::vector<std::vector<double>> combinations(const BakeSettings& base,
                                              const std::vector<SweepAxis>& axes,
                                              SweepApply apply) {
  std::vector<std::vector<double>> combos{{}};
  for (const SweepAxis& ax : axes) {
    std::vector<std::vector<double>> next;
    for (const auto& c : combos)
      for (double v : ax.values) {
        BakeSettings probe = base;
        apply(probe, ax.name, v);
        next.push_back(c);
        next.back().push_back(v);
      }
    combos.swap(next);
  }
  if (combos.size() > 256)
    throw UsageError(
        fmt::format("--vary makes {} combinations; at most 256 are run", combos.size()));
  return combos;
}

void writeSweepFiles(const std::string& outDir, const nlohmann::json& report,
                     const std::vector<SweepAxis>& axes,
                     const std::vector<std::vector<double>>& combos, bool texels) {
  const nlohmann::json& runs = report["sweep"]["runs"];
  makeDirectories(outDir);
  writeFileAtomic((std::filesystem::path(outDir) / "sweep.json").string(), report.dump(2) + "\n");
  // Error against time: one series per value of the first axis (a 1-D sweep is one series),
  // points along the last axis; the reference itself (error 0) cannot sit on a log scale.
  std::vector<PlotSeries> series;
  const char* colours[] = {"#c0392b", "#2471a3", "#27ae60", "#8e44ad",
                           "#d35400", "#16a085", "#7f8c8d", "#2c3e50"};
  const std::string measure = texels ? "texel_error_median" : "node_error_max";
  for (size_t k = 0; k < runs.size(); ++k) {
    const std::string label = axes.size() == 1 ? "by " + axes[0].name
                                               : fmt::format("{}={:g}", axes[0].name, combos[k][0]);
    auto it = std::find_if(series.begin(), series.end(),
                           [&](const PlotSeries& p) { return p.name == label; });
    if (it == series.end()) {
      series.push_back({label, colours[series.size() % 8], {}, {}});
      it = series.end() - 1;
    }
    it->points.push_back(
        {runs[k]["timings_s"]["total"].get<double>(), runs[k][measure].get<double>()});
    it->labels.push_back(fmt::format("{:g}", combos[k].back()));
  }
  writeFileAtomic(
      (std::filesystem::path(outDir) / "sweep.svg").string(),
      svgLogPlot(
          fmt::format("Accuracy against time: {}", report["scene"]["file"].get<std::string>()),
          "bake time (s)",
          texels ? "texel error (median, relative)" : "node B error (max, relative)", series));
}

}  // namespace

SweepAxis parseSweepAxis(const std::string& spec) {
  const size_t eq = spec.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 >= spec.size())
    throw UsageError(fmt::format(
        "--vary '{}' must look like NAME=V1,V2,... (for example hemicube-res=32,64,128)", spec));
  SweepAxis axis{spec.substr(0, eq), {}};
  if (!findAxis(axis.name)) {
    std::string names;
    for (const AxisInfo& a : kAxes) names += std::string(names.empty() ? "" : ", ") + a.name;
    throw UsageError(
        fmt::format("--vary: '{}' cannot be varied (use one of {})", axis.name, names));
  }
  std::stringstream ss(spec.substr(eq + 1));
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t used = 0;
    double v = 0.0;
    try {
      v = std::stod(item, &used);
    } catch (...) {
      used = 0;
    }
    if (used == 0 || used != item.size() || !std::isfinite(v))
      throw UsageError(fmt::format("--vary {}: '{}' is not a number", axis.name, item));
    axis.values.push_back(v);
  }
  if (axis.values.empty()) throw UsageError(fmt::format("--vary {}: no values given", axis.name));
  return axis;
}

nlohmann::json runSweep(const BakeSettings& base, const std::vector<SweepAxis>& axes,
                        SweepApply apply, const RunContext& ctx, bool quiet, std::ostream& err,
                        const SweepReference& reference) {
  if (axes.empty()) throw UsageError("sweep needs at least one --vary NAME=V1,V2,...");
  for (size_t a = 0; a < axes.size(); ++a)
    for (size_t b = a + 1; b < axes.size(); ++b)
      if (axes[a].name == axes[b].name)
        throw UsageError("--vary " + axes[a].name + " is given twice");
  const std::vector<std::vector<double>> combos = combinations(base, axes, apply);
  std::vector<double> finest;
  for (const SweepAxis& ax : axes)
    finest.push_back(findAxis(ax.name)->finerIsLarger
                         ? *std::max_element(ax.values.begin(), ax.values.end())
                         : *std::min_element(ax.values.begin(), ax.values.end()));

  std::vector<BakeResult> results(combos.size());
  size_t refIndex = 0;
  RunContext quietCtx = ctx;
  quietCtx.progress = {};
  quietCtx.warn = {};
  for (size_t k = 0; k < combos.size(); ++k) {
    BakeSettings s = base;
    s.output.outDir.clear();
    for (size_t a = 0; a < axes.size(); ++a) apply(s, axes[a].name, combos[k][a]);
    if (!quiet) {
      std::string what;
      for (size_t a = 0; a < axes.size(); ++a)
        what += fmt::format(" {}={:g}", axes[a].name, combos[k][a]);
      err << fmt::format("sweep: run {}/{}:{}\n", k + 1, combos.size(), what);
    }
    results[k] = runBakePipeline(s, quietCtx);
    if (combos[k] == finest) refIndex = k;
  }

  const BakeResult& ref = results[refIndex];
  const std::vector<Probe> probes = base.lightmaps ? makeProbes(ref) : std::vector<Probe>{};
  nlohmann::json refSettings;
  for (size_t a = 0; a < axes.size(); ++a) refSettings[axes[a].name] = combos[refIndex][a];
  const Truth truth = reference.pathTrace
                          ? pathTracedTruth(ref, probes, base, reference.samples, ctx)
                          : finestTruth(ref, probes, refSettings.dump());
  nlohmann::json runs = nlohmann::json::array();
  for (size_t k = 0; k < combos.size(); ++k) {
    const BakeResult& r = results[k];
    nlohmann::json settings;
    for (size_t a = 0; a < axes.size(); ++a) settings[axes[a].name] = combos[k][a];
    const auto [nodeMax, nodeMean] = nodeError(r, truth);
    nlohmann::json run = {{"settings", settings},
                          {"timings_s", timingsJson(r.scene.timings, r.seconds)},
                          {"patches", r.scene.patches.size()},
                          {"node_error_max", nodeMax},
                          {"node_error_mean", nodeMean},
                          {"reference", !reference.pathTrace && k == refIndex}};
    if (!probes.empty()) texelError(r, probes, truth, &run);
    runs.push_back(run);
  }
  nlohmann::json vary = nlohmann::json::object();
  for (const SweepAxis& ax : axes) vary[ax.name] = ax.values;
  nlohmann::json report = {{"scene", sceneJson(ref.scene)},
                           {"sweep",
                            {{"vary", vary},
                             {"reference", truth.name},
                             {"reference_method", reference.pathTrace ? "pathtrace" : "finest"},
                             {"probes", probes.size()},
                             {"runs", runs}}}};
  if (!base.output.outDir.empty())
    writeSweepFiles(base.output.outDir, report, axes, combos, !probes.empty());
  return report;
}

void printSweepSummary(const nlohmann::json& r, std::ostream& out) {
  const auto& sw = r["sweep"];
  out << fmt::format("{}: sweep against {} ({} texel probes)\n",
                     r["scene"]["file"].get<std::string>(), sw["reference"].get<std::string>(),
                     sw["probes"].get<size_t>());
  std::string head;
  for (const auto& [k, v] : sw["runs"][0]["settings"].items()) head += fmt::format("{:>14} ", k);
  out << head
      << fmt::format("{:>8} {:>9} {:>9} {:>9} {:>9} {:>11} {:>11} {:>10} {:>10} {:>10} {:>10}\n",
                     "patches", "total_s", "ff_s", "solve_s", "lmaps_s", "node_B_max",
                     "node_B_mean", "texel_med", "texel_p95", "texel_rms", "texel_max");
  for (const auto& run : sw["runs"]) {
    std::string line;
    for (const auto& [k, v] : run["settings"].items())
      line += fmt::format("{:>14g} ", v.get<double>());
    const auto& t = run["timings_s"];
    auto phase = [&](const char* p) { return t.contains(p) ? t[p].get<double>() : 0.0; };
    line += fmt::format("{:>8} {:>9.3f} {:>9.3f} {:>9.3f} {:>9.3f} {:>11.3g} {:>11.3g}",
                        run["patches"].get<size_t>(), phase("total"), phase("formfactors"),
                        phase("solve"), phase("lightmaps"), run["node_error_max"].get<double>(),
                        run["node_error_mean"].get<double>());
    if (run.contains("texel_error_rms"))
      line +=
          fmt::format(" {:>10.3g} {:>10.3g} {:>10.3g} {:>10.3g}",
                      run["texel_error_median"].get<double>(), run["texel_error_p95"].get<double>(),
                      run["texel_error_rms"].get<double>(), run["texel_error_max"].get<double>());
    out << line << (run["reference"].get<bool>() ? "   (reference)" : "") << "\n";
  }
}

}  // namespace baker
