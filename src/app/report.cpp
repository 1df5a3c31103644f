// JSON from typed results (SPEC.md "report.json"). Key names are the contract scripts rely on.
#include "app/report.h"

#include <algorithm>

namespace baker {
namespace {

bool emits(const glm::dvec3& e) { return e.x > 0.0 || e.y > 0.0 || e.z > 0.0; }

nlohmann::json shadowsJson(const ShadowPlan& s) {
  if (!s.needed)
    return {{"name", "shadows"},
            {"reason", "no punctual lights: area emitters are shadowed by the hemicube itself"}};
  return {{"name", "shadows"}, {"method", toString(s.method)}, {"reason", s.reason}};
}

nlohmann::json reachabilityJson(const ReachabilityPlan& rp) {
  nlohmann::json j = {
      {"name", "reachability"}, {"method", rp.checked ? "portals" : "none"}, {"reason", rp.reason}};
  if (!rp.checked) return j;
  const Reachability& r = rp.result;
  j["regions"] = r.regions;
  j["lit_regions"] = r.litRegions;
  j["portals"] = r.portals;
  j["unreachable_patches"] = r.unreachablePatches;
  j["unreachable_area"] = r.unreachableArea;
  j["time_s"] = r.seconds;
  return j;
}

nlohmann::json lightmapJson(const BakeResult& r, const BakeSettings& s) {
  const Lightmaps& maps = r.maps;
  nlohmann::json j = {{"texel_size", maps.texelSize},
                      {"supersample", s.lightmap.supersample},
                      {"padding", s.lightmap.padding},
                      {"max_lightmap_size", s.lightmap.maxSize},
                      {"surfaces", maps.surfaces.size()},
                      {"texels", maps.H.size()},
                      {"covered_texels", maps.coveredTexels},
                      {"hidden_texels", maps.hiddenTexels},
                      {"samples", maps.samples},
                      {"shadow_rays", maps.shadowRays},
                      {"gather_records", maps.gatherRecords},
                      {"gather_rays_per_record", maps.gatherRaysPerRecord},
                      {"gather_rays", maps.gatherRays},

                      {"atlas_size", maps.atlasSize},
                      {"pages", maps.pages},
                      {"fill", maps.fill}};
  const SeamStats& seam = maps.seams;
  j["seams"] = {{"angle_limit_deg", kSmoothEdgeDegrees},
                {"edges", seam.edges},
                {"separated_edges", seam.separatedEdges},
                {"points", seam.points},
                {"max_jump", seam.maxJump},
                {"p95_jump", seam.p95Jump},
                {"median_jump", seam.medianJump}};
  if (seam.points) {
    const Scene& sc = r.scene;
    auto nodeName = [&](SurfaceId sid) {
      return sc.level.nodes[sc.surfaces.surfaces[sid].node].name;
    };
    j["seams"]["worst"] = {{"surfaces", {seam.worst.a, seam.worst.b}},
                           {"nodes", {nodeName(seam.worst.a), nodeName(seam.worst.b)}},
                           {"point", vec3Json(seam.worstPoint)}};
  }
  if (s.output.outDir.empty()) return j;
  const WrittenFiles& f = r.files;
  j["exposure"] = f.exposure;
  j["exposure_automatic"] = !(s.output.exposure > 0.0);
  j["files"] = f.files;
  j["preview_view"] = f.previewView;
  j["write_s"] = {{"images", f.imageSeconds}, {"glb", f.glbSeconds}, {"preview", f.previewSeconds}};
  return j;
}

}  // namespace

nlohmann::json vec3Json(const glm::dvec3& v) { return {v.x, v.y, v.z}; }

nlohmann::json timingsJson(const PhaseTimer& timer, double total) {
  nlohmann::json j = nlohmann::json::object();
  for (const auto& [k, v] : timer.seconds) j[k] = v;
  j["total"] = total >= 0.0 ? total : timer.total();
  return j;
}

nlohmann::json sceneJson(const Scene& scene) {
  const Level& level = scene.level;
  size_t emitterSurfaces = 0;
  for (const Surface& s : scene.surfaces.surfaces)
    if (emits(level.materials[s.material].emission)) ++emitterSurfaces;
  size_t emitterPatches = 0;
  double area = 0.0;
  for (size_t p = 0; p < scene.patches.size(); ++p) {
    area += scene.patches.area[p];
    if (emits(scene.patches.emission[p])) ++emitterPatches;
  }
  nlohmann::json j = {
      {"file", level.path},
      {"triangles", level.triangleCount()},
      {"surfaces", scene.surfaces.surfaces.size()},
      {"patches", scene.patches.size()},
      {"emitters", emitterSurfaces},
      {"emitter_patches", emitterPatches},
      {"lights", level.lights.size()},
      {"cameras", level.cameras.size()},
      {"nodes", level.nodes.size()},
      {"materials", level.materials.size()},
      {"area", area},
      {"bounds", {{"min", vec3Json(level.boundsMin)}, {"max", vec3Json(level.boundsMax)}}},
      {"degenerate_triangles", level.stats.degenerateTriangles},
      {"skipped_point_primitives", level.stats.skippedPointPrimitives},
      {"skipped_line_primitives", level.stats.skippedLinePrimitives},
      {"welded_vertices", scene.surfaces.stats.weldedVertices},
      {"open_edges", scene.surfaces.stats.boundaryEdges},
      {"non_manifold_faces", scene.surfaces.stats.nonManifoldFaces},
      {"merged_slivers", scene.patches.mergedSlivers},
  };
  if (level.isQuakeMap)
    j["map"] = {{"entities", level.stats.mapEntities},
                {"light_entities", level.stats.mapLightEntities},
                {"brushes", level.stats.mapBrushes},
                {"skipped_brushes", level.stats.mapSkippedBrushes},
                {"liquid_brushes", level.stats.mapLiquidBrushes},
                {"faces", level.stats.mapFaces},
                {"outside_triangles_removed", level.stats.mapOutsideTriangles}};
  return j;
}

nlohmann::json nodesJson(const Scene& scene, const Radiosity* solution) {
  struct Acc {
    size_t triangles = 0, surfaces = 0, patches = 0;
    double area = 0.0;
    glm::dvec3 emission{0.0}, reflectance{0.0};
  };
  std::vector<Acc> acc(scene.level.nodes.size());
  for (NodeId n : scene.level.triangleNode) ++acc[n].triangles;
  for (const Surface& s : scene.surfaces.surfaces) ++acc[s.node].surfaces;
  const Patches& P = scene.patches;
  for (size_t p = 0; p < P.size(); ++p) {
    Acc& a = acc[P.node[p]];
    ++a.patches;
    a.area += P.area[p];
    a.emission += P.area[p] * P.emission[p];
    a.reflectance += P.area[p] * P.reflectance[p];
  }
  const std::vector<NodeSolution> solved =
      solution ? nodeSolutions(scene, *solution) : std::vector<NodeSolution>{};
  nlohmann::json list = nlohmann::json::array();
  for (size_t n = 0; n < acc.size(); ++n) {
    const Acc& a = acc[n];
    if (a.triangles == 0) continue;  // lights, cameras and empty group nodes
    const double inv = a.area > 0.0 ? 1.0 / a.area : 0.0;
    nlohmann::json j = {{"name", scene.level.nodes[n].name},
                        {"triangles", a.triangles},
                        {"surfaces", a.surfaces},
                        {"patches", a.patches},
                        {"area", a.area},
                        {"emission", vec3Json(a.emission * inv)},
                        {"reflectance", vec3Json(a.reflectance * inv)}};
    if (solution && solved[n].area > 0) {
      j["irradiance"] = vec3Json(solved[n].irradiance);
      j["radiosity"] = vec3Json(solved[n].radiosity);
    }
    list.push_back(j);
  }
  return list;
}

nlohmann::json sealJson(const SealPlan& s) {
  nlohmann::json j = {{"checked", s.checked}, {"reason", s.reason}};
  if (!s.checked || s.loaded) return j;
  const Seal& r = s.result;
  j.update({{"sealed", r.sealed},
            {"bsp_exact", r.exact},
            {"leaves", r.leaves},
            {"portals", r.portals},
            {"covered_portals", r.sealedPortals},
            {"outside_leaves", r.outsideLeaves},
            {"regions", r.regions},
            {"empty_regions", r.emptyRegions},
            {"time_s", r.seconds}});
  return j;
}

nlohmann::json planJson(const BakePlan& plan) {
  nlohmann::json skipped = nlohmann::json::array();
  for (const Skip& k : plan.skipped) skipped.push_back({{"name", k.name}, {"reason", k.reason}});
  nlohmann::json effects = plan.effects;
  if (plan.lightmaps) effects.push_back("lightmaps");
  if (!plan.lightmapsSkipped.empty())
    skipped.push_back({{"name", "lightmaps"}, {"reason", plan.lightmapsSkipped}});
  nlohmann::json j = {{"effects", effects},
                      {"skipped", skipped},
                      {"shadows", shadowsJson(plan.shadows)},
                      {"seal", sealJson(plan.seal)},
                      {"reachability", reachabilityJson(plan.reachability)}};
  if (plan.seal.result.leak) {
    const LeakPath& l = *plan.seal.result.leak;
    nlohmann::json path = nlohmann::json::array();
    for (const glm::dvec3& p : l.path) path.push_back(vec3Json(p));
    j["leak"] = {
        {"source", l.source}, {"from", vec3Json(l.from)}, {"to", vec3Json(l.to)}, {"path", path}};
  }
  const RefinementPlan& rf = plan.refinement;
  nlohmann::json refined = nlohmann::json::array();
  for (const RefinementPlan::Refined& r : rf.refined)
    refined.push_back(
        {{"surface", r.surface}, {"node", r.node}, {"jump", r.jump}, {"cells", r.cells}});
  j["refinement"] = {{"passes", rf.passes},        {"passes_run", rf.passesRun},
                     {"threshold", rf.threshold},  {"first_patches", rf.firstPatches},
                     {"patches", rf.patches},      {"cells_refined", rf.cellsRefined},
                     {"refined", refined},         {"worst_jump", rf.worstJump},
                     {"worst_node", rf.worstNode}, {"above_threshold", rf.aboveThreshold},
                     {"reason", rf.reason}};
  // With or without texels: the same emitters give the patches their first bounce per point.
  j["lightmap_split"] = {{"name", "direct light"},
                         {"texel_emitter_surfaces", plan.split.texelEmitterSurfaces},
                         {"patch_emitter_surfaces", plan.split.patchEmitterSurfaces},
                         {"reason", plan.split.reason}};
  return j;
}

nlohmann::json settingsJson(const BakeSettings& s, const Scene& scene, unsigned threads) {
  return {{"patch_size", scene.patches.patchSize},
          {"max_reflectance", s.patch.maxReflectance},
          {"formfactors", toString(s.formFactors.method)},
          {"hemicube_res", s.formFactors.resolution},
          {"samples", s.formFactors.samples},
          {"rotate", s.formFactors.rotate},
          {"sampled_rows", s.formFactors.sampledRowShare},
          {"sampled_row_rays", s.formFactors.sampledRowRays},
          {"seed", s.formFactors.seed},
          {"threads", resolveThreads(threads)},
          {"solver", toString(s.solver.method)},
          {"tolerance", s.solver.tolerance},
          {"max_iterations", s.solver.maxIterations},
          {"ambient", s.solver.ambient},
          {"balance_rows", s.solver.balanceRows},
          {"overshoot", s.solver.overshoot},
          {"link_tolerance", s.solver.linkTolerance},
          {"refine", s.refinement.passes},
          {"refine_threshold", s.refinement.threshold},
          {"max_matrix_memory",
           s.solver.maxMatrixBytes > 0 ? s.solver.maxMatrixBytes : defaultMatrixMemoryLimit()},
          {"shadows", toString(s.shadows)},
          {"simulate_all", s.simulateAll},
          {"quality", s.quality},
          {"texel_size", s.lightmap.texelSize > 0 ? nlohmann::json(s.lightmap.texelSize)
                                                  : nlohmann::json("default")},
          {"supersample", s.lightmap.supersample},
          {"padding", s.lightmap.padding},
          {"emitter_points", s.lightmap.emitterPoints},
          {"gather_rays", s.lightmap.gatherRays},
          {"gather_spacing", s.lightmap.gatherSpacing},
          {"gather_passes", s.lightmap.gatherPasses},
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
    j["ambient"] = vec3Json(r.ambient);
    j["absorbable_unshot_fraction"] = r.absorbableUnshot;
    j["rows_sampled"] = r.sampledRows;
    j["sampled_row_rays"] = r.sampledRowRays;
    const RowBalance& b = r.balance;
    if (b.balanced)
      j["reciprocity"] = {{"balanced", true},          {"rows_shot", b.rowsShot},
                          {"rows_added", b.rowsAdded}, {"balance_sweeps", b.balanceSweeps},
                          {"sweeps", b.sweeps},        {"change", b.change},
                          {"time_s", b.seconds}};
    else if (!b.reason.empty())
      j["reciprocity"] = {{"balanced", false}, {"reason", b.reason}, {"rows_shot", b.rowsShot}};
  }
  if (r.method == SolverMethod::Hierarchical) {
    j["links"] = r.links;
    j["exact_links"] = r.exactLinks;
    j["refinement_rounds"] = r.refinementRounds;
    j["unrefined_links"] = r.unrefinedLinks;
    j["link_time_s"] = r.rowSeconds;
  }
  return j;
}

nlohmann::json energyJson(const Energy& e) {
  return {{"emitted", vec3Json(e.emitted)},
          {"absorbed", vec3Json(e.absorbed)},
          {"absorbed_back_faces", vec3Json(e.absorbedBackFaces)},
          {"unshot", vec3Json(e.unshot)},
          {"escaped", vec3Json(e.escaped)}};
}

nlohmann::json patchAreaJson(const Patches& patches) {
  if (patches.size() == 0) return {{"min", 0}, {"median", 0}, {"max", 0}};
  std::vector<double> a = patches.area;
  std::sort(a.begin(), a.end());
  return {{"min", a.front()}, {"median", a[a.size() / 2]}, {"max", a.back()}};
}

nlohmann::json bakeReportJson(const BakeResult& r, const BakeSettings& s, unsigned threads) {
  nlohmann::json plan = planJson(r.plan);
  plan["lightmap_split"]["punctual_lights"] = r.scene.level.lights.size();
  if (!r.leakFiles.empty()) plan["leak"]["files"] = r.leakFiles;
  nlohmann::json report = {{"scene", sceneJson(r.scene)},
                           {"settings", settingsJson(s, r.scene, threads)},
                           {"plan", plan},
                           {"solver", solverJson(r.solution)},
                           {"energy", energyJson(r.solution.energy)},
                           {"nodes", nodesJson(r.scene, &r.solution)},
                           {"warnings", r.scene.warnings}};
  if (s.lightmaps) {
    report["lightmaps"] = lightmapJson(r, s);
    report["settings"]["texel_size"] = r.maps.texelSize;  // the effective value, default or not
  }
  report["timings_s"] = timingsJson(r.scene.timings, r.seconds);
  report["memory_peak_mb"] = r.memoryPeakMb;
  return report;
}

nlohmann::json compareReportJson(const CompareResult& c, const BakeSettings& s, unsigned threads) {
  nlohmann::json gsJ = solverJson(c.gaussSeidel), prJ = solverJson(c.progressive);
  gsJ["nodes"] = nodesJson(c.scene, &c.gaussSeidel);
  prJ["nodes"] = nodesJson(c.scene, &c.progressive);
  gsJ["energy"] = energyJson(c.gaussSeidel.energy);
  prJ["energy"] = energyJson(c.progressive.energy);
  nlohmann::json hrJ = solverJson(c.hierarchical);
  hrJ["nodes"] = nodesJson(c.scene, &c.hierarchical);
  hrJ["energy"] = energyJson(c.hierarchical.energy);
  hrJ["max_rel_diff"] = c.hierarchicalMaxRelDiff;
  hrJ["mean_rel_diff"] = c.hierarchicalMeanRelDiff;
  nlohmann::json report = {{"scene", sceneJson(c.scene)},
                           {"settings", settingsJson(s, c.scene, threads)},
                           {"plan", planJson(c.plan)},
                           {"compare",
                            {{"progressive", prJ},
                             {"gauss_seidel", gsJ},
                             {"hierarchical", hrJ},
                             {"max_rel_diff", c.maxRelDiff},
                             {"mean_rel_diff", c.meanRelDiff},
                             {"formfactor_time_s", c.matrixInfo.seconds},
                             {"balance_time_s", c.matrixInfo.balanceSeconds},
                             {"balance_sweeps", c.matrixInfo.balanceSweeps},
                             {"reciprocity_defect", c.matrixInfo.reciprocityDefect},
                             {"matrix_bytes", c.matrixBytes}}},
                           {"warnings", c.scene.warnings}};
  report["timings_s"] = timingsJson(c.scene.timings, c.seconds);
  report["memory_peak_mb"] = c.memoryPeakMb;
  return report;
}

}  // namespace baker
