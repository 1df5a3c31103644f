// The bake and compare commands: run the stages in order, time each (SPEC.md timings_s), and
// assemble the report. Progressive refinement computes its rows on demand; the solver reports
// the wall time of those row computations, which is the form-factor phase.
#include "app/bake.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>

#include "app/plot.h"
#include "app/progress.h"
#include "app/scene.h"
#include "bspray/bsp.h"
#include "bspray/portals.h"
#include "common/atomic_file.h"
#include "common/error.h"
#include "common/numeric.h"
#include "solver/punctual.h"

namespace baker {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
nlohmann::json vec(const glm::dvec3& v) { return {v.x, v.y, v.z}; }

nlohmann::json settingsJson(const BakeSettings& s, const Scene& scene) {
  return {{"patch_size", scene.patches.patchSize},
          {"max_reflectance", s.patch.maxReflectance},
          {"formfactors", toString(s.formFactors.method)},
          {"hemicube_res", s.formFactors.resolution},
          {"samples", s.formFactors.samples},
          {"rotate", s.formFactors.rotate},
          {"seed", s.formFactors.seed},
          {"threads", resolveThreads(s.formFactors.threads)},
          {"solver", toString(s.solver.method)},
          {"tolerance", s.solver.tolerance},
          {"max_iterations", s.solver.maxIterations},
          {"ambient", s.solver.ambient},
          {"overshoot", s.solver.overshoot},
          {"max_matrix_memory",
           s.solver.maxMatrixBytes > 0 ? s.solver.maxMatrixBytes : defaultMatrixMemoryLimit()},
          {"shadows", s.shadows},
          {"simulate_all", s.simulateAll},
          {"quality", s.quality},
          {"texel_size", s.lightmap.texelSize > 0 ? nlohmann::json(s.lightmap.texelSize)
                                                  : nlohmann::json("default")},
          {"supersample", s.lightmap.supersample},
          {"padding", s.lightmap.padding},
          {"emitter_points", s.lightmap.emitterPoints},
          {"lightmaps", s.lightmaps}};
}

nlohmann::json solverJson(const Radiosity& r) {
  const char* key = r.method == SolverMethod::Progressive ? "unshot_fraction" : "residual";
  nlohmann::json hist = nlohmann::json::array();
  for (const HistoryPoint& h : r.history)
    hist.push_back({{"iteration", h.iteration}, {"time_s", h.seconds}, {key, h.value}});
  nlohmann::json j = {{"method", toString(r.method)},
                      {"iterations", r.iterations},
                      {"converged", r.converged},
                      {key, r.finalValue},
                      {"history", hist},
                      {"time_s", r.seconds}};
  if (r.method == SolverMethod::Progressive) {
    j["ambient"] = vec(r.ambient);
    j["absorbable_unshot_fraction"] = r.absorbableUnshot;
  }
  return j;
}

nlohmann::json energyJson(const Energy& e) {
  return {{"emitted", vec(e.emitted)},
          {"absorbed", vec(e.absorbed)},
          {"absorbed_back_faces", vec(e.absorbedBackFaces)},
          {"unshot", vec(e.unshot)},
          {"escaped", vec(e.escaped)}};
}

// SPEC.md `nodes`: area-weighted H and B per node, with area, emission and reflectance.
nlohmann::json solutionNodesJson(const Scene& scene, const Radiosity& r) {
  nlohmann::json list = nodesJson(scene);
  std::vector<glm::dvec3> H(scene.level.nodes.size(), glm::dvec3(0.0)), B = H;
  std::vector<double> area(scene.level.nodes.size(), 0.0);
  const Patches& P = scene.patches;
  for (PatchId p = 0; p < P.size(); ++p) {
    H[P.node[p]] += P.area[p] * r.H[p];
    B[P.node[p]] += P.area[p] * r.B[p];
    area[P.node[p]] += P.area[p];
  }
  for (auto& n : list) {
    for (size_t k = 0; k < scene.level.nodes.size(); ++k)
      if (scene.level.nodes[k].name == n["name"].get<std::string>() && area[k] > 0) {
        n["irradiance"] = vec(H[k] / area[k]);
        n["radiosity"] = vec(B[k] / area[k]);
        break;
      }
  }
  return list;
}

void checkFinite(const Radiosity& r, const std::string& file) {
  for (size_t i = 0; i < r.B.size(); ++i)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(r.B[i][c]) || !std::isfinite(r.H[i][c]))
        throw InvariantError(fmt::format("{}: the {} solution has a non-finite value at patch {}",
                                         file, toString(r.method), i));
}

struct Prepared {
  Scene scene;
  std::vector<glm::dvec3> directH;
  std::unique_ptr<Occluder> occluder;  // null when nothing needed shadows
  nlohmann::json shadowPlan;           // what casts shadows, and why
};

// --shadows: the solid BSP when asked or, with auto, when the level is closed; Embree otherwise.
std::unique_ptr<Occluder> makeOccluder(const BakeSettings& s, Scene& scene, nlohmann::json* plan) {
  // Issue 7: where no surface can shadow another (a convex room, a floor under a lamp), no
  // shadow ray can be blocked, so none is traced. Only under --shadows auto; --simulate-all
  // traces them anyway, for checking.
  if (s.shadows == "auto" && !s.simulateAll) {
    const auto t0 = Clock::now();
    const bool clear = nothingCanShadow(scene.level, scene.surfaces,
                                        eps::kCoplanarDistanceRelative * scene.level.size());
    scene.timings.add("bsp", since(t0));
    if (clear) {
      *plan = {{"name", "shadows"},
               {"method", "none"},
               {"reason",
                "no surface can shadow another (every corner of the level lies in front of every "
                "surface's plane, "
                "every light too), so no shadow ray is traced (override with --simulate-all)"}};
      return std::make_unique<NoOccluder>();
    }
  }
  const Closedness closed = checkClosed(scene.surfaces);
  if (s.shadows == "bsp" && !closed.closed)
    throw ComputeError(scene.level.path,
                       fmt::format("--shadows bsp needs a closed level, and this one has {}; use "
                                   "--shadows embree or auto",
                                   closed.describe()));
  if (s.shadows != "embree" && closed.closed) {
    const auto t0 = Clock::now();
    SolidBsp tree;
    if (!s.loadBsp.empty()) {
      tree = loadSolidBsp(s.loadBsp);
      if (tree.fingerprint != levelFingerprint(scene.level, scene.surfaces))
        throw InputError(s.loadBsp, "was built for other geometry than " + scene.level.path +
                                        " (its fingerprint differs); rebuild it with --save-bsp");
    } else {
      tree = buildSolidBsp(scene.level, scene.surfaces);
    }
    if (!s.saveBsp.empty()) saveSolidBsp(tree, s.saveBsp);
    scene.timings.add("bsp", since(t0));
    *plan = {{"name", "shadows"},
             {"method", "bsp"},
             {"reason", fmt::format("the level is closed: solid BSP with {} nodes, depth {}",
                                    tree.stats.nodes, tree.stats.depth)}};
    return std::make_unique<BspOccluder>(std::move(tree));
  }
  const auto t0 = Clock::now();
  auto embree = std::make_unique<EmbreeOccluder>(scene.patches, scene.level.size());
  scene.timings.add("bsp", since(t0));  // the shadow structure's build, whichever it is
  *plan = {{"name", "shadows"},
           {"method", "embree"},
           {"reason", s.shadows == "embree"
                          ? std::string("asked for with --shadows embree")
                          : fmt::format("the level is not closed ({}), so a solid BSP would leak",
                                        closed.describe())}};
  return embree;
}

// `forLightmaps`: texels need shadow rays even when the level has no punctual lights.
Prepared prepare(const BakeSettings& s, std::ostream& err, bool forLightmaps) {
  Prepared p{prepareScene(s.level, s.patch), {}, nullptr, {}};
  if (!s.quiet)
    for (const std::string& w : p.scene.warnings)
      err << "baker: warning: " << p.scene.level.path << ": " << w << "\n";
  if (!p.scene.level.lights.empty() || forLightmaps)
    p.occluder = makeOccluder(s, p.scene, &p.shadowPlan);
  if (!p.scene.level.lights.empty()) {
    const auto t0 = Clock::now();
    p.directH = directPunctualIrradiance(p.scene.level, p.scene.patches, *p.occluder, 1,
                                         s.formFactors.threads);
    p.scene.timings.add("lights", since(t0));
  } else if (!forLightmaps) {
    p.shadowPlan = {
        {"name", "shadows"},
        {"reason", "no punctual lights: area emitters are shadowed by the hemicube itself"}};
  }
  return p;
}

bool nothingEmits(const Scene& scene, const std::vector<glm::dvec3>& directH) {
  for (const glm::dvec3& e : scene.patches.emission)
    if (e.x > 0 || e.y > 0 || e.z > 0) return false;
  for (const glm::dvec3& h : directH)
    if (h.x > 0 || h.y > 0 || h.z > 0) return false;
  return true;
}

// `patches`: how many the matrix spans (the reachable ones in a bake, issue 7).
void checkMatrixMemory(const BakeSettings& s, const Scene& scene, size_t patches) {
  const double limit =
      s.solver.maxMatrixBytes > 0 ? s.solver.maxMatrixBytes : defaultMatrixMemoryLimit();
  const double need = matrixBytesUpperBound(patches);
  if (need > limit)
    throw ComputeError(
        scene.level.path,
        fmt::format("the full form-factor matrix for {} patches may need up to {:.2f} GB, over "
                    "--max-matrix-memory {:.2f} GB; use a larger --patch-size, raise the limit, "
                    "or use --solver progressive",
                    patches, need / 1e9, limit / 1e9));
}

// The directory was made by prepareOutDir before any work.
void writeReport(const BakeSettings& s, const nlohmann::json& report) {
  if (s.outDir.empty()) return;
  writeFileAtomic((std::filesystem::path(s.outDir) / "report.json").string(),
                  report.dump(2) + "\n");
}

// The output directory is made (or found unwritable) before any work, not after a long bake.
void prepareOutDir(const BakeSettings& s) {
  if (!s.outDir.empty()) makeDirectories(s.outDir);
}

template <class T>
std::vector<T> gather(const std::vector<T>& v, const std::vector<PatchId>& oldOf) {
  if (v.empty()) return v;
  std::vector<T> out(oldOf.size());
  for (size_t q = 0; q < oldOf.size(); ++q) out[q] = v[oldOf[q]];
  return out;
}

// A solution over the reachable patches, spread over all of them (the rest exactly 0).
void scatter(Radiosity* r, const std::vector<PatchId>& oldOf, size_t all) {
  for (std::vector<glm::dvec3>* v : {&r->B, &r->H, &r->Hdirect}) {
    std::vector<glm::dvec3> full(all, glm::dvec3(0.0));
    for (size_t q = 0; q < oldOf.size() && q < v->size(); ++q) full[oldOf[q]] = (*v)[q];
    *v = std::move(full);
  }
}

}  // namespace

nlohmann::json runBake(const BakeSettings& s, std::ostream& err, BakeArtifacts* keep) {
  const auto tStart = Clock::now();
  prepareOutDir(s);
  Prepared prep = prepare(s, err, s.lightmaps);
  Scene& scene = prep.scene;
  LightmapSettings lms = s.lightmap;
  lms.maxReflectance = s.patch.maxReflectance;
  lms.threads = s.formFactors.threads;
  if (s.simulateAll) lms.texelEmitterBudget = INFINITY;  // every emitter per texel, for checking
  LightmapSplit split = s.lightmaps
                            ? chooseLightmapSplit(scene.level, scene.surfaces, scene.patches, lms)
                            : LightmapSplit{};
  SolverSettings solverSettings = s.solver;
  // Without lightmaps nothing is recomputed per texel; Hdirect then counts every emitter.
  solverSettings.directEmitters = split.texelEmitter;
  // Issue 7: only the patches light can reach are solved (SP); the others stay exactly 0.
  const bool dark = nothingEmits(scene, prep.directH) && !s.simulateAll;
  Reachability reach;
  nlohmann::json reachJson = {{"name", "reachability"},
                              {"method", "none"},
                              {"reason", "--simulate-all: every patch is solved"}};
  if (!s.simulateAll) {
    // No lights and no lightmaps: the solid BSP is built for this check alone (honouring
    // --load-bsp and --save-bsp), where the level is closed.
    if (!prep.occluder && s.shadows != "embree" && checkClosed(scene.surfaces).closed && !dark) {
      nlohmann::json unused;
      prep.occluder = makeOccluder(s, scene, &unused);
    }
    reachJson = planReachability(scene, s.shadows, prep.occluder.get(), &reach);
    if (reach.decided) scene.timings.add("portals", reach.seconds);
  }
  const bool cut = reach.decided && reach.unreachablePatches > 0;
  std::vector<PatchId> oldOf;
  Patches reachable;
  std::vector<glm::dvec3> directH = prep.directH;
  if (cut) {
    reachable = subsetPatches(scene.patches, reach.reachable, &oldOf);
    directH = gather(prep.directH, oldOf);
    solverSettings.directEmitters = gather(split.texelEmitter, oldOf);
  }
  if (reach.decided) {  // sources only light the regions they are in, also where nothing is dark
    split.surfaceRegions = surfaceRegions(scene.patches, reach);
    split.patchRegions = reach.patchRegions;
    split.lightRegions = reach.lightRegions;
  }
  const Patches& SP = cut ? reachable : scene.patches;
  // Issue 7, open levels: the tolerance counts only light that can still land somewhere.
  solverSettings.absorbableTolerance = !s.simulateAll;
  Radiosity r;
  const auto t0 = Clock::now();
  double ffSeconds = 0.0;
  // Issue 7's first rule: with nothing emitting, the solution is zero everywhere (B = E + rho H
  // with E = 0 and no punctual light has the unique solution 0 for rho < 1): no form factors,
  // no solve. --simulate-all runs the full computation anyway, for checking.
  bool black = !s.simulateAll;
  for (const glm::dvec3& rho : scene.patches.reflectance) black = black && rho == glm::dvec3(0.0);
  if (dark) {
    r.method = s.solver.method;
    r.B.assign(SP.size(), glm::dvec3(0.0));
    r.H = r.Hdirect = r.B;
    r.converged = true;
    r.history.push_back({0, 0.0, 0.0});
  } else if (black) {
    // Issue 7: with every reflectance zero nothing is reflected, so B = E and H is one bounce
    // from the emitters: the rows of the emitting patches only (progressive refinement stops
    // after shooting each once), never the full matrix, whichever solver was asked for.
    SolverSettings once = solverSettings;
    once.method = SolverMethod::Progressive;
    std::unique_ptr<FormFactorEngine> engine =
        makeFormFactorEngine(SP, s.formFactors, scene.level.size());
    ProgressBar bar(err, "solve", !s.quiet);
    r = solveProgressive(SP, *engine, directH, once, bar.callback());
    bar.finish();
    ffSeconds = r.rowSeconds;
  } else if (s.solver.method == SolverMethod::GaussSeidel) {
    checkMatrixMemory(s, scene, SP.size());
    ProgressBar bar(err, "form factors", !s.quiet);
    FormFactorMatrix F =
        computeFormFactorMatrix(SP, s.formFactors, scene.level.size(), bar.callback());
    bar.finish();
    balanceReciprocity(SP, &F);
    ffSeconds = F.seconds + F.balanceSeconds;
    ProgressBar sbar(err, "solve", !s.quiet);
    r = solveGaussSeidel(SP, F, directH, solverSettings, sbar.callback());
    sbar.finish();
  } else {
    std::unique_ptr<FormFactorEngine> engine =
        makeFormFactorEngine(SP, s.formFactors, scene.level.size());
    ProgressBar bar(err, "solve", !s.quiet);
    r = solveProgressive(SP, *engine, directH, solverSettings, bar.callback());
    bar.finish();
    ffSeconds = r.rowSeconds;
  }
  if (cut) scatter(&r, oldOf, scene.patches.size());
  checkFinite(r, scene.level.path);
  scene.timings.add("formfactors", ffSeconds);
  scene.timings.add("solve", since(t0) - ffSeconds);
  nlohmann::json plan = planJson(scene, false);
  if (dark)
    plan["skipped"].push_back(
        {{"name", "formfactors and solve"},
         {"reason",
          "nothing emits light, so every B and H is zero (override with --simulate-all)"}});
  if (r.method == SolverMethod::Progressive && !dark && !black &&
      r.energy.escaped != glm::dvec3(0.0)) {
    const double share =
        (r.energy.escaped.x + r.energy.escaped.y + r.energy.escaped.z) /
        std::max(1e-300, r.energy.emitted.x + r.energy.emitted.y + r.energy.emitted.z);
    plan["effects"].push_back(fmt::format(
        "escape: {:.1f}% of the emitted light leaves the level (energy.escaped); {}", 100.0 * share,
        s.simulateAll ? "the tolerance counts all unshot light (--simulate-all)"
                      : "the tolerance counts only unshot light that can still land "
                        "(solver.absorbable_unshot_fraction)"));
  }
  // bake knows what it did: its entry replaces info's generic one.
  nlohmann::json kept = nlohmann::json::array();
  for (auto& k : plan["skipped"])
    if (k["name"] != "interreflection") kept.push_back(k);
  plan["skipped"] = kept;
  if (black && !dark)
    plan["skipped"].push_back(
        {{"name", "interreflection"},
         {"reason", fmt::format("every reflectance is zero, so only direct light: {} emitter rows "
                                "of form factors instead of {} "
                                "and no {} iteration (override with --simulate-all)",
                                r.iterations, scene.patches.size(), toString(s.solver.method))}});
  plan["reachability"] = reachJson;
  if (cut) plan["skipped"].push_back(unreachableSkip(scene, reach));
  plan["shadows"] = prep.shadowPlan;  // what was used (info's plan says what auto would use)
  if (prep.shadowPlan.value("method", "") == "none")
    plan["skipped"].push_back({{"name", "shadow rays"}, {"reason", prep.shadowPlan["reason"]}});
  nlohmann::json lightmapJson;
  Lightmaps maps;
  if (s.lightmaps) {
    const auto tl = Clock::now();
    ProgressBar lbar(err, "lightmaps", !s.quiet);
    maps = bakeLightmaps(scene.level, scene.surfaces, scene.patches, r, *prep.occluder, split, lms,
                         lbar.callback());
    lbar.finish();
    scene.timings.add("lightmaps", since(tl));
    for (const std::string& w : maps.warnings) {
      if (!s.quiet) err << "baker: warning: " << scene.level.path << ": " << w << "\n";
      scene.warnings.push_back(w);
    }
    for (const glm::vec3& h : maps.H)
      if (!std::isfinite(h.x) || !std::isfinite(h.y) || !std::isfinite(h.z) || h.x < 0 || h.y < 0 ||
          h.z < 0)
        throw InvariantError(
            fmt::format("{}: a lightmap texel is negative or not finite", scene.level.path));
    plan["lightmap_split"] = {{"name", "direct light"},
                              {"texel_emitter_surfaces", split.texelEmitterSurfaces},
                              {"patch_emitter_surfaces", split.patchEmitterSurfaces},
                              {"punctual_lights", scene.level.lights.size()},
                              {"reason", split.reason}};
    plan["effects"].push_back("lightmaps");
    lightmapJson = {{"texel_size", maps.texelSize},
                    {"supersample", lms.supersample},
                    {"padding", lms.padding},
                    {"max_lightmap_size", lms.maxSize},
                    {"surfaces", maps.surfaces.size()},
                    {"texels", maps.H.size()},
                    {"covered_texels", maps.coveredTexels},
                    {"samples", maps.samples},
                    {"shadow_rays", maps.shadowRays},
                    {"atlas_size", maps.atlasSize},
                    {"pages", maps.pages},
                    {"fill", maps.fill}};
  } else {
    plan["skipped"].push_back(
        {{"name", "lightmaps"}, {"reason", "--no-lightmaps: the patch solution only"}});
  }
  nlohmann::json report = {{"scene", sceneJson(scene)},
                           {"settings", settingsJson(s, scene)},
                           {"plan", plan},
                           {"solver", solverJson(r)},
                           {"energy", energyJson(r.energy)},
                           {"nodes", solutionNodesJson(scene, r)},
                           {"warnings", scene.warnings}};
  // Written twice on purpose: the first write is timed, the second puts that time in the file.
  const auto tWrite = Clock::now();
  if (s.lightmaps && !s.outDir.empty()) {
    OutputSettings os;
    os.outDir = s.outDir;
    os.exposure = s.exposure;
    os.perSurface = s.perSurface;
    const WrittenFiles files =
        writeLightmapOutputs(scene.level, scene.surfaces, scene.patches, maps, os);
    lightmapJson["exposure"] = files.exposure;
    lightmapJson["exposure_automatic"] = !(s.exposure > 0.0);
    lightmapJson["files"] = files.files;
    lightmapJson["preview_view"] = files.previewView;
    lightmapJson["write_s"] = {{"images", files.imageSeconds},
                               {"glb", files.glbSeconds},
                               {"preview", files.previewSeconds}};
  }
  if (s.lightmaps) {
    report["lightmaps"] = lightmapJson;
    report["settings"]["texel_size"] = maps.texelSize;  // the effective value, default or not
  }
  report["timings_s"] = scene.timings.json();
  writeReport(s, report);
  scene.timings.add("write", since(tWrite));
  scene.timings.seconds.erase("total");
  report["timings_s"] = scene.timings.json();
  report["timings_s"]["total"] = since(tStart);
  writeReport(s, report);
  if (keep) {
    keep->surfaces = std::move(scene.surfaces);
    keep->maps = std::move(maps);
  }
  return report;
}

nlohmann::json runCompare(const BakeSettings& s, std::ostream& err) {
  const auto tStart = Clock::now();
  prepareOutDir(s);
  Prepared prep = prepare(s, err, false);
  Scene& scene = prep.scene;
  checkMatrixMemory(s, scene, scene.patches.size());
  ProgressBar bar(err, "form factors", !s.quiet);
  FormFactorMatrix F =
      computeFormFactorMatrix(scene.patches, s.formFactors, scene.level.size(), bar.callback());
  bar.finish();
  balanceReciprocity(scene.patches, &F);
  scene.timings.add("formfactors", F.seconds + F.balanceSeconds);
  SolverSettings gsSettings = s.solver, prSettings = s.solver;
  gsSettings.method = SolverMethod::GaussSeidel;
  prSettings.method = SolverMethod::Progressive;
  const auto t0 = Clock::now();
  Radiosity gs = solveGaussSeidel(scene.patches, F, prep.directH, gsSettings);
  MatrixRowEngine rows(F);
  Radiosity pr = solveProgressive(scene.patches, rows, prep.directH, prSettings);
  scene.timings.add("solve", since(t0));
  checkFinite(gs, scene.level.path);
  checkFinite(pr, scene.level.path);

  // Per patch, per channel: |B_pr - B_gs| / max(|B_gs|, floor), the floor 1e-9 of the largest B
  // so that black patches do not divide by zero.
  double maxB = 0.0;
  for (const glm::dvec3& b : gs.B) maxB = std::max({maxB, b.x, b.y, b.z});
  const double floor = std::max(1e-300, 1e-9 * maxB);
  double maxRel = 0.0, sumRel = 0.0;
  for (PatchId p = 0; p < scene.patches.size(); ++p) {
    double rel = 0.0;
    for (int c = 0; c < 3; ++c)
      rel =
          std::max(rel, std::abs(pr.B[p][c] - gs.B[p][c]) / std::max(std::abs(gs.B[p][c]), floor));
    maxRel = std::max(maxRel, rel);
    sumRel += rel;
  }
  const double meanRel = scene.patches.size() ? sumRel / scene.patches.size() : 0.0;
  nlohmann::json gsJ = solverJson(gs), prJ = solverJson(pr);
  gsJ["nodes"] = solutionNodesJson(scene, gs);
  prJ["nodes"] = solutionNodesJson(scene, pr);
  gsJ["energy"] = energyJson(gs.energy);
  prJ["energy"] = energyJson(pr.energy);
  nlohmann::json report = {{"scene", sceneJson(scene)},
                           {"settings", settingsJson(s, scene)},
                           {"plan", planJson(scene, false)},
                           {"compare",
                            {{"progressive", prJ},
                             {"gauss_seidel", gsJ},
                             {"max_rel_diff", maxRel},
                             {"mean_rel_diff", meanRel},
                             {"formfactor_time_s", F.seconds},
                             {"balance_time_s", F.balanceSeconds},
                             {"balance_sweeps", F.balanceSweeps},
                             {"reciprocity_defect", F.reciprocityDefect},
                             {"matrix_bytes", F.bytes()}}},
                           {"warnings", scene.warnings}};
  report["timings_s"] = scene.timings.json();
  report["timings_s"]["total"] = since(tStart);
  if (!s.outDir.empty()) {
    writeReport(s, report);
    writeFileAtomic((std::filesystem::path(s.outDir) / "convergence.svg").string(),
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
  if (r.contains("lightmaps")) {
    const auto& l = r["lightmaps"];
    out << fmt::format(
        "lightmaps: {} texels of {:.3g} units ({} covered) on {} atlas page(s) of {} wide, fill "
        "{:.0f}%, "
        "{} shadow rays\n",
        l["texels"].get<uint64_t>(), l["texel_size"].get<double>(),
        l["covered_texels"].get<uint64_t>(), l["pages"].get<int>(), l["atlas_size"].get<int>(),
        100.0 * l["fill"].get<double>(), l["shadow_rays"].get<uint64_t>());
    out << "direct light: " << r["plan"]["lightmap_split"]["reason"].get<std::string>() << "\n";
  }
  if (r["plan"].contains("shadows") && r["plan"]["shadows"].contains("method") &&
      r["plan"]["shadows"]["method"] != "none")
    out << "shadows: " << r["plan"]["shadows"]["method"].get<std::string>() << ": "
        << r["plan"]["shadows"]["reason"].get<std::string>() << "\n";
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
  for (const char* k : {"progressive", "gauss_seidel"}) {
    const auto& s = c[k];
    const bool prog = std::string(k) == "progressive";
    out << fmt::format("  {:<13} {:>7} iterations in {:.4f} s, {} ({} {:.3g})\n", k,
                       s["iterations"].get<uint64_t>(), s["time_s"].get<double>(),
                       s["converged"].get<bool>() ? "converged" : "NOT converged",
                       prog ? "unshot" : "residual",
                       s[prog ? "unshot_fraction" : "residual"].get<double>());
  }
  out << fmt::format("  per-patch relative difference of B: max {:.3g}, mean {:.3g}\n",
                     c["max_rel_diff"].get<double>(), c["mean_rel_diff"].get<double>());
  out << fmt::format("{:<24} {:>28} {:>28}\n", "node", "B progressive (r g b)",
                     "B gauss-seidel (r g b)");
  const auto& pn = c["progressive"]["nodes"];
  const auto& gn = c["gauss_seidel"]["nodes"];
  for (size_t i = 0; i < pn.size(); ++i) {
    if (!pn[i].contains("radiosity")) continue;
    auto v = [](const nlohmann::json& a) {
      return fmt::format("{:8.4g} {:8.4g} {:8.4g}", a[0].get<double>(), a[1].get<double>(),
                         a[2].get<double>());
    };
    out << fmt::format("{:<24} {:>28} {:>28}\n", pn[i]["name"].get<std::string>(),
                       v(pn[i]["radiosity"]), v(gn[i]["radiosity"]));
  }
}

}  // namespace baker
