// `baker info` and the scene summaries shared by every command's report.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <ostream>

#include "app/scene.h"
#include "bspray/bsp.h"
#include "bspray/occluder.h"
#include "common/numeric.h"

namespace baker {
namespace {

double seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

nlohmann::json vec(const glm::dvec3& v) { return {v.x, v.y, v.z}; }

bool emits(const glm::dvec3& e) { return e.x > 0.0 || e.y > 0.0 || e.z > 0.0; }

}  // namespace

nlohmann::json PhaseTimer::json() const {
  nlohmann::json j = nlohmann::json::object();
  double total = 0.0;
  for (const auto& [k, v] : seconds) {
    j[k] = v;
    total += v;
  }
  j["total"] = total;
  return j;
}

Scene prepareScene(const std::string& path, const PatchSettings& settings) {
  Scene scene;
  auto t0 = std::chrono::steady_clock::now();
  scene.level = loadLevel(path);
  auto t1 = std::chrono::steady_clock::now();
  scene.surfaces = buildSurfaces(scene.level);
  auto t2 = std::chrono::steady_clock::now();
  scene.patches = buildPatches(scene.level, scene.surfaces, settings);
  auto t3 = std::chrono::steady_clock::now();
  scene.timings.add("load", seconds(t0, t1));
  scene.timings.add("surfaces", seconds(t1, t2));
  scene.timings.add("patches", seconds(t2, t3));
  scene.warnings = scene.level.warnings;
  scene.warnings.insert(scene.warnings.end(), scene.patches.warnings.begin(),
                        scene.patches.warnings.end());
  return scene;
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
  return {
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
      {"bounds", {{"min", vec(level.boundsMin)}, {"max", vec(level.boundsMax)}}},
      {"degenerate_triangles", level.stats.degenerateTriangles},
      {"skipped_point_primitives", level.stats.skippedPointPrimitives},
      {"skipped_line_primitives", level.stats.skippedLinePrimitives},
      {"welded_vertices", scene.surfaces.stats.weldedVertices},
      {"open_edges", scene.surfaces.stats.boundaryEdges},
      {"non_manifold_faces", scene.surfaces.stats.nonManifoldFaces},
      {"merged_slivers", scene.patches.mergedSlivers},
  };
}

nlohmann::json nodesJson(const Scene& scene) {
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
  nlohmann::json list = nlohmann::json::array();
  for (size_t n = 0; n < acc.size(); ++n) {
    const Acc& a = acc[n];
    if (a.triangles == 0) continue;  // lights, cameras and empty group nodes
    const double inv = a.area > 0.0 ? 1.0 / a.area : 0.0;
    list.push_back({{"name", scene.level.nodes[n].name},
                    {"triangles", a.triangles},
                    {"surfaces", a.surfaces},
                    {"patches", a.patches},
                    {"area", a.area},
                    {"emission", vec(a.emission * inv)},
                    {"reflectance", vec(a.reflectance * inv)}});
  }
  return list;
}

nlohmann::json planReachability(const Scene& scene, const std::string& shadows,
                                const Occluder* occluder, Reachability* out) {
  nlohmann::json j = {{"name", "reachability"}, {"method", "none"}};
  bool lit = !scene.level.lights.empty();
  for (const glm::dvec3& e : scene.patches.emission) lit = lit || emits(e);
  const bool convex =
      occluder ? dynamic_cast<const NoOccluder*>(occluder) != nullptr
               : shadows == "auto" &&
                     nothingCanShadow(scene.level, scene.surfaces,
                                      eps::kCoplanarDistanceRelative * scene.level.size());
  const auto* bspOccluder = dynamic_cast<const BspOccluder*>(occluder);
  const Closedness closed = checkClosed(scene.surfaces);
  SolidBsp built;
  const SolidBsp* tree = bspOccluder ? &bspOccluder->tree() : nullptr;
  if (!lit) {
    j["reason"] = "nothing emits light";
    return j;
  }
  if (convex) {
    j["reason"] =
        "no surface can shadow another, so empty space is one region and the light fills it";
    return j;
  }
  if (!tree) {
    if (shadows == "embree") {
      j["reason"] = "--shadows embree: no solid BSP to find sealed regions in";
      return j;
    }
    if (!closed.closed) {
      j["reason"] = "the level is not closed (" + closed.describe() +
                    "), so its empty space is not divided into sealed regions";
      return j;
    }
    if (occluder) {  // a closed level shadowed by something else than its BSP
      j["reason"] = "no solid BSP was built for this bake";
      return j;
    }
    built = buildSolidBsp(scene.level, scene.surfaces);
    tree = &built;
  }
  *out = findReachable(scene.level, scene.patches, *tree);
  j["method"] = "portals";
  j["reason"] =
      out->decided
          ? out->reason +
                "; lightmap texels trace no ray to an emitter or light in a region their surface "
                "does not face"
          : "not decided, every patch is solved: " + out->reason;
  j["regions"] = out->regions;
  j["lit_regions"] = out->litRegions;
  j["portals"] = out->portals;
  j["unreachable_patches"] = out->unreachablePatches;
  j["unreachable_area"] = out->unreachableArea;
  j["time_s"] = out->seconds;
  return j;
}

nlohmann::json unreachableSkip(const Scene& scene, const Reachability& r) {
  double area = 0.0;
  for (const Surface& f : scene.surfaces.surfaces) area += f.area;
  const std::vector<uint8_t> dark = darkSurfaces(scene.patches, r);
  return {
      {"name", "unreachable surfaces"},
      {"reason",
       fmt::format("{} of {} patches ({:.1f}% of the area; {} whole surfaces) face only the {} of "
                   "{} regions of "
                   "empty space that no emitter or light opens onto (solid BSP portals): B = H = 0 "
                   "there, with "
                   "no form factors, solve or shadow rays (override with --simulate-all)",
                   r.unreachablePatches, scene.patches.size(),
                   100.0 * r.unreachableArea / std::max(area, 1e-300),
                   std::count(dark.begin(), dark.end(), 1), r.regions - r.litRegions, r.regions)}};
}

nlohmann::json planJson(const Scene& scene, bool reachability) {
  nlohmann::json effects = nlohmann::json::array(), skipped = nlohmann::json::array();
  size_t emitterPatches = 0;
  bool anyReflectance = false;
  for (size_t p = 0; p < scene.patches.size(); ++p) {
    if (emits(scene.patches.emission[p])) ++emitterPatches;
    const glm::dvec3& r = scene.patches.reflectance[p];
    if (r.x > 0.0 || r.y > 0.0 || r.z > 0.0) anyReflectance = true;
  }
  const size_t lights = scene.level.lights.size();
  if (emitterPatches == 0 && lights == 0) {
    skipped.push_back({{"name", "lighting"},
                       {"reason",
                        "nothing emits light: no emissive material and no "
                        "KHR_lights_punctual light; every result is zero"}});
  } else {
    if (emitterPatches)
      effects.push_back(fmt::format("emission ({} emitting patches)", emitterPatches));
    if (lights) effects.push_back(fmt::format("punctual lights ({})", lights));
    if (anyReflectance)
      effects.push_back("interreflection");
    else
      skipped.push_back({{"name", "interreflection"},
                         {"reason", "every reflectance is zero: direct light only"}});
  }
  // Grey: every material and light the same in all three channels. Noted, not skipped: the
  // channels share every form factor, and the per-channel arithmetic is a few per cent of a
  // bake (docs/measurements.md), so solving one instead of three would save nothing measurable.
  bool grey = true;
  for (size_t p = 0; p < scene.patches.size() && grey; ++p) {
    const glm::dvec3 &r = scene.patches.reflectance[p], &e = scene.patches.emission[p];
    grey = r.x == r.y && r.y == r.z && e.x == e.y && e.y == e.z;
  }
  for (const PunctualLight& l : scene.level.lights)
    grey = grey && l.color.x == l.color.y && l.color.y == l.color.z;
  if (grey && (emitterPatches || lights))
    effects.push_back(
        "grey (all channels equal; solved together, since channels share every form factor)");
  // What --shadows auto would choose (bake repeats this in plan.shadows).
  nlohmann::json shadows = {{"name", "shadows"}};
  if (nothingCanShadow(scene.level, scene.surfaces,
                       eps::kCoplanarDistanceRelative * scene.level.size())) {
    shadows["method"] = "none";
    shadows["reason"] =
        "no surface can shadow another (every corner lies in front of every surface's plane): no "
        "shadow rays";
  } else {
    const Closedness closed = checkClosed(scene.surfaces);
    shadows["method"] = closed.closed ? "bsp" : "embree";
    shadows["reason"] =
        closed.closed
            ? std::string("the level is closed: a solid BSP answers shadow rays")
            : "the level is not closed: " + closed.describe() + "; Embree answers shadow rays";
  }
  nlohmann::json plan = {{"effects", effects}, {"skipped", skipped}, {"shadows", shadows}};
  if (reachability) {
    Reachability r;
    plan["reachability"] = planReachability(scene, "auto", nullptr, &r);
    if (r.decided && r.unreachablePatches > 0) plan["skipped"].push_back(unreachableSkip(scene, r));
  }
  return plan;
}

nlohmann::json patchAreaJson(const Patches& patches) {
  if (patches.size() == 0) return {{"min", 0}, {"median", 0}, {"max", 0}};
  std::vector<double> a = patches.area;
  std::sort(a.begin(), a.end());
  return {{"min", a.front()}, {"median", a[a.size() / 2]}, {"max", a.back()}};
}

void printInfo(const Scene& scene, bool asJson, std::ostream& out) {
  const nlohmann::json sc = sceneJson(scene), plan = planJson(scene),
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
                        {"timings_s", scene.timings.json()}};
    out << j.dump(2) << "\n";
    return;
  }
  const Level& L = scene.level;
  out << fmt::format("level      {}\n", L.path);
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
  out << "plan\n";
  for (const auto& e : plan["effects"]) out << "  simulate  " << e.get<std::string>() << "\n";
  for (const auto& s : plan["skipped"])
    out << "  skip      " << s["name"].get<std::string>() << ": " << s["reason"].get<std::string>()
        << "\n";
  out << "  shadows   " << plan["shadows"]["method"].get<std::string>() << ": "
      << plan["shadows"]["reason"].get<std::string>() << "\n";
  out << "  reach     " << plan["reachability"]["method"].get<std::string>() << ": "
      << plan["reachability"]["reason"].get<std::string>() << "\n";
}

}  // namespace baker
