// `baker info`: what the level holds and the plan a bake would make for it.
#include "app/info.h"

#include <fmt/format.h>

#include <ostream>

#include "app/report.h"

namespace baker {

namespace {

void printPlan(const BakePlan& plan, std::ostream& out) {
  out << "plan\n";
  for (const std::string& e : plan.effects) out << "  simulate  " << e << "\n";
  if (plan.lightmaps) out << "  simulate  lightmaps\n";
  for (const Skip& k : plan.skipped) out << "  skip      " << k.name << ": " << k.reason << "\n";
  out << "  seal      " << plan.seal.reason << "\n";
  if (plan.seal.result.leak) {
    const LeakPath& l = *plan.seal.result.leak;
    out << fmt::format(
        "  leak      from {} [{:.6g}, {:.6g}, {:.6g}] out at [{:.6g}, {:.6g}, {:.6g}] "
        "({} points; bake -o writes leak.pts and leak.gltf)\n",
        l.source, l.from.x, l.from.y, l.from.z, l.to.x, l.to.y, l.to.z, l.path.size());
  }
  out << "  shadows   " << toString(plan.shadows.method) << ": " << plan.shadows.reason << "\n";
  out << "  reach     " << (plan.reachability.checked ? "portals" : "none") << ": "
      << plan.reachability.reason << "\n";
  if (plan.lightmaps) out << "  direct    " << plan.split.reason << "\n";
}

}  // namespace

void printInfo(const Scene& scene, bool asJson, std::ostream& out) {
  // The plan a default bake would make (--shadows auto, lightmaps), with the reachability check
  // done here on a closed level (building its solid BSP).
  const PlanOptions options;
  BakePlan bakePlan = makePlan(scene, options);
  planReachability(&bakePlan, scene, nullptr, options);
  const nlohmann::json sc = sceneJson(scene), plan = planJson(bakePlan),
                       areas = patchAreaJson(scene.patches);
  if (asJson) {
    nlohmann::json j = {{"scene", sc},
                        {"settings", {{"patch_size", scene.patches.patchSize}}},
                        {"patch_area", areas},
                        {"plan", plan},
                        {"nodes", nodesJson(scene)},
                        {"tolerances",
                         {{"weld", scene.surfaces.stats.weldTolerance},
                          {"plane", scene.surfaces.stats.planeTolerance},
                          {"angle_rad", scene.surfaces.stats.angleTolerance}}},
                        {"warnings", scene.warnings},
                        {"timings_s", timingsJson(scene.timings)}};
    out << j.dump(2) << "\n";
    return;
  }
  const Level& L = scene.level;
  out << fmt::format("level      {}\n", L.path);
  if (L.isQuakeMap)
    out << fmt::format(
        "map        {} entities ({} lights), {} brushes ({} clip/trigger volumes and {} liquids "
        "not baked), {} faces after CSG, {} triangles only the void saw removed\n",
        L.stats.mapEntities, L.stats.mapLightEntities, L.stats.mapBrushes,
        L.stats.mapSkippedBrushes, L.stats.mapLiquidBrushes, L.stats.mapFaces,
        L.stats.mapOutsideTriangles);
  out << fmt::format(
      "triangles  {} ({} degenerate dropped; {} point and {} line primitives skipped)\n",
      L.triangleCount(), L.stats.degenerateTriangles, L.stats.skippedPointPrimitives,
      L.stats.skippedLinePrimitives);
  out << fmt::format(
      "vertices   {} after welding within {:.3g} ({} open edges, {} non-manifold faces)\n",
      scene.surfaces.stats.weldedVertices, scene.surfaces.stats.weldTolerance,
      scene.surfaces.stats.boundaryEdges, scene.surfaces.stats.nonManifoldFaces);
  out << fmt::format("surfaces   {} (coplanar within {:.3g} rad and {:.3g} units)\n",
                     scene.surfaces.surfaces.size(), scene.surfaces.stats.angleTolerance,
                     scene.surfaces.stats.planeTolerance);
  out << fmt::format("patches    {} at patch size {:g} ({} slivers merged)\n", scene.patches.size(),
                     scene.patches.patchSize, scene.patches.mergedSlivers);
  out << fmt::format("patch area min {:.4g}, median {:.4g}, max {:.4g}\n",
                     areas["min"].get<double>(), areas["median"].get<double>(),
                     areas["max"].get<double>());
  out << fmt::format("emitters   {} surfaces ({} patches), {} punctual lights\n",
                     sc["emitters"].get<size_t>(), sc["emitter_patches"].get<size_t>(),
                     L.lights.size());
  out << fmt::format("area       {:.6g}\n", sc["area"].get<double>());
  out << fmt::format("bounds     [{:.6g}, {:.6g}, {:.6g}] .. [{:.6g}, {:.6g}, {:.6g}]\n",
                     L.boundsMin.x, L.boundsMin.y, L.boundsMin.z, L.boundsMax.x, L.boundsMax.y,
                     L.boundsMax.z);
  out << fmt::format("cameras    {}\n", L.cameras.size());
  out << "nodes\n";
  out << fmt::format("  {:<24} {:>9} {:>8} {:>8} {:>12}  {:<24} {}\n", "name", "triangles",
                     "surfaces", "patches", "area", "reflectance", "emission");
  for (const auto& n : nodesJson(scene)) {
    auto v = [](const nlohmann::json& a) {
      return fmt::format("{:.3g} {:.3g} {:.3g}", a[0].get<double>(), a[1].get<double>(),
                         a[2].get<double>());
    };
    out << fmt::format("  {:<24} {:>9} {:>8} {:>8} {:>12.6g}  {:<24} {}\n",
                       n["name"].get<std::string>(), n["triangles"].get<size_t>(),
                       n["surfaces"].get<size_t>(), n["patches"].get<size_t>(),
                       n["area"].get<double>(), v(n["reflectance"]), v(n["emission"]));
  }
  printPlan(bakePlan, out);
}

}  // namespace baker
