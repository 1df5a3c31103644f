// The plan's rules (plan.h lists them), each decided once with its reason.
#include "plan/plan.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "bspray/bsp.h"
#include "common/enum_names.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/polygon3.h"

namespace baker {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

bool emits(const glm::dvec3& e) { return e.x > 0.0 || e.y > 0.0 || e.z > 0.0; }

size_t emittingPatches(const Patches& P) {
  return size_t(std::count_if(P.emission.begin(), P.emission.end(), emits));
}

bool convex(const Scene& scene) {
  return nothingCanShadow(scene.level, scene.surfaces, lightPoints(scene.level),
                          eps::kCoplanarDistanceRelative * scene.level.size());
}

// Grey: every material and light the same in all three channels. Noted, not skipped: the
// channels share every form factor, and the per-channel arithmetic is a few per cent of a bake
// (docs/measurements.md), so solving one instead of three would save nothing measurable.
bool grey(const Scene& scene, const LevelLights& lights) {
  const Patches& P = scene.patches;
  for (size_t p = 0; p < P.size(); ++p) {
    const glm::dvec3 &r = P.reflectance[p], &e = P.emission[p];
    if (!(r.x == r.y && r.y == r.z && e.x == e.y && e.y == e.z)) return false;
  }
  return lights.grey;
}

void planEffects(const Scene& scene, BakePlan* plan) {
  const size_t emitterPatches = emittingPatches(scene.patches);
  const LevelLights levelLights = describeLevelLights(scene.level);
  const size_t lights = levelLights.count;
  bool anyReflectance = false;
  for (const glm::dvec3& r : scene.patches.reflectance) anyReflectance = anyReflectance || emits(r);
  plan->noReflection = !anyReflectance;
  if (!levelLights.sunSkipped.empty()) plan->skipped.push_back({"sun", levelLights.sunSkipped});
  if (emitterPatches == 0 && lights == 0) {
    plan->skipped.push_back({"lighting",
                             "nothing emits light: no emissive material and no "
                             "KHR_lights_punctual light; every result is zero"});
    return;
  }
  if (emitterPatches)
    plan->effects.push_back(fmt::format("emission ({} emitting patches)", emitterPatches));
  if (lights) plan->effects.push_back(levelLights.effect);
  if (anyReflectance)
    plan->effects.push_back("interreflection");
  else
    plan->skipped.push_back({"interreflection", "every reflectance is zero: direct light only"});
  if (grey(scene, levelLights))
    plan->effects.push_back(
        "grey (all channels equal; solved together, since channels share every form factor)");
}

// A point of patch p: its centroid when it is one convex piece; else the centroid of its largest
// piece (a patch of several pieces can be L-shaped, its centroid off the patch and, on a brush
// level, inside the brush next to it, which is the void).
glm::dvec3 pointOnPatch(const Patches& P, PatchId p) {
  if (P.pieceOffsets[p + 1] - P.pieceOffsets[p] == 1) return P.centroid[p];
  double best = -1.0;
  glm::dvec3 at = P.centroid[p];
  for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q) {
    const Polygon3 piece(P.vertices.begin() + P.vertexOffsets[q],
                         P.vertices.begin() + P.vertexOffsets[q + 1]);
    const double a = polygonArea(piece);
    if (a <= best) continue;
    best = a;
    if (a > 0.0) at = polygonCentroid(piece);
  }
  return at;
}

// What the outside flood starts against: every punctual light at a position and every emitting
// patch's front.
std::vector<SealSource> sealSources(const Scene& scene) {
  std::vector<SealSource> out;
  for (const LightPoint& l : lightPoints(scene.level))
    if (!l.atInfinity) out.push_back({"light " + l.name, l.position, glm::dvec3(0.0)});
  const Patches& P = scene.patches;
  for (PatchId p = 0; p < P.size(); ++p)
    if (emits(P.emission[p]))
      out.push_back(
          {"emitter " + scene.level.nodes[P.node[p]].name, pointOnPatch(P, p), P.normal[p]});
  return out;
}

// The solid BSP and its flood fill (or the saved tree, trusted: only sealed, exact trees are
// saved, and its fingerprint says it is this geometry's).
void planSeal(const Scene& scene, const PlanOptions& o, BakePlan* plan) {
  const auto t0 = Clock::now();
  SealPlan& sp = plan->seal;
  sp.checked = true;
  if (!o.loadBsp.empty()) {
    SolidBsp tree = loadSolidBsp(o.loadBsp);
    if (tree.fingerprint != levelFingerprint(scene.level, scene.surfaces))
      throw InputError(o.loadBsp, "was built for other geometry than " + scene.level.path +
                                      " (its fingerprint differs); rebuild it with --save-bsp");
    sp.loaded = true;
    sp.result.sealed = sp.result.exact = true;
    sp.reason = "sealed and exact, as found by the bake that saved " + o.loadBsp;
    plan->bsp = std::make_shared<const SolidBsp>(std::move(tree));
  } else {
    SealedBsp built = buildSealedBsp(scene.level, scene.surfaces, sealSources(scene));
    sp.result = std::move(built.seal);
    sp.reason = sp.result.describe();
    plan->bsp = std::make_shared<const SolidBsp>(std::move(built.tree));
  }
  sp.seconds = since(t0);
}

// --shadows: none where nothing can shadow (auto only), the solid BSP when asked or, with auto,
// when the level is sealed and the tree exact; Embree otherwise.
ShadowPlan planShadows(const Scene& scene, const PlanOptions& o, BakePlan* plan) {
  ShadowPlan s;
  s.needed = describeLevelLights(scene.level).count > 0 || o.lightmaps;
  if (o.shadows == ShadowMethod::Auto && !o.simulateAll && convex(scene)) {
    s.method = ShadowMethod::None;
    s.reason =
        "no surface can shadow another (every corner of the level lies in front of every "
        "surface's plane, every light too), so no shadow ray is traced (override with "
        "--simulate-all)";
    plan->seal.reason = "not checked: " + s.reason.substr(0, s.reason.find(" ("));
    return s;
  }
  if (o.shadows == ShadowMethod::Embree) {
    s.method = ShadowMethod::Embree;
    s.reason = "asked for with --shadows embree";
    plan->seal.reason = "not checked: --shadows embree builds no solid BSP";
    return s;
  }
  planSeal(scene, o, plan);
  const SealPlan& sp = plan->seal;
  if (sp.bspExact()) {
    s.method = ShadowMethod::Bsp;
    s.reason = "the level is sealed: a solid BSP answers shadow rays";
  } else if (o.shadows == ShadowMethod::Bsp) {
    s.method = ShadowMethod::Bsp;
    s.reason = "asked for with --shadows bsp, but " + sp.reason;
  } else {
    s.method = ShadowMethod::Embree;
    s.reason = sp.result.leak ? "the level leaks (seal): its outside is not solid, so a solid "
                                "BSP cannot answer shadow rays"
               : !sp.result.sealed
                   ? "no empty space is enclosed (seal), so a solid BSP has nothing to answer"
                   : "a surface has empty space on both sides (seal), which no solid BSP blocks";
  }
  return s;
}

std::string unreachableReason(const Scene& scene, const Reachability& r) {
  double area = 0.0;
  for (const Surface& f : scene.surfaces.surfaces) area += f.area;
  const std::vector<uint8_t> dark = darkSurfaces(scene.patches, r);
  return fmt::format(
      "{} of {} patches ({:.1f}% of the area; {} whole surfaces) face only the {} of {} regions "
      "of empty space that no emitter or light opens onto (solid BSP portals): B = H = 0 there, "
      "with no form factors, solve or shadow rays (override with --simulate-all)",
      r.unreachablePatches, scene.patches.size(),
      100.0 * r.unreachableArea / std::max(area, eps::kTinyPositive),
      std::count(dark.begin(), dark.end(), 1), r.regions - r.litRegions, r.regions);
}

// Why the portal flood cannot run, or "" when it can (then *tree is the BSP to flood).
std::string reachabilityBlocker(const Scene& scene, const BakePlan& plan, const Occluder* occluder,
                                const PlanOptions& o, const SolidBsp** tree) {
  bool lit = describeLevelLights(scene.level).count > 0;
  for (const glm::dvec3& e : scene.patches.emission) lit = lit || emits(e);
  if (!lit) return "nothing emits light";
  const bool isConvex =
      occluder ? !occluder->canBlock() : o.shadows == ShadowMethod::Auto && convex(scene);
  if (isConvex)
    return "no surface can shadow another, so empty space is one region and the light fills it";
  if (o.shadows == ShadowMethod::Embree)
    return "--shadows embree: no solid BSP to find sealed regions in";
  if (!plan.seal.sealed())
    return "the level is not sealed (" + plan.seal.reason +
           "), so its empty space is not divided into sealed regions";
  *tree = occluder && occluder->solidBsp() ? occluder->solidBsp() : plan.bsp.get();
  return *tree ? "" : "no solid BSP was built for this bake";
}

}  // namespace

double PhaseTimer::total() const {
  double t = 0.0;
  for (const auto& [k, v] : seconds) t += v;
  return t;
}

Scene prepareScene(const std::string& path, const PatchSettings& settings,
                   const std::vector<std::string>& wads) {
  Scene scene;
  auto t0 = Clock::now();
  scene.level = loadLevel(path, wads);
  scene.timings.add("load", since(t0));
  t0 = Clock::now();
  scene.surfaces = buildSurfaces(scene.level);
  scene.timings.add("surfaces", since(t0));
  if (scene.level.isQuakeMap) {
    // Faces only the void sees go, as a map compiler's outside fill removes them; a leaking map
    // keeps them and says where it leaks (the plan's seal check will say so again).
    t0 = Clock::now();
    std::vector<SealSource> sources;
    for (const LightPoint& l : lightPoints(scene.level))
      if (!l.atInfinity) sources.push_back({"light " + l.name, l.position, glm::dvec3(0.0)});
    for (const Camera& c : scene.level.cameras) sources.push_back({c.name, c.position, {}});
    const OutsideFill fill = fillOutside(&scene.level, scene.surfaces, sources);
    if (fill.seal.leak)
      scene.level.warnings.push_back("no outside fill, every face is kept: " +
                                     fill.seal.describe());
    else if (!fill.seal.sealed)
      scene.level.warnings.push_back("no outside fill: " + fill.seal.describe());
    scene.level.stats.mapOutsideTriangles = fill.removedTriangles;
    if (fill.removedTriangles) scene.surfaces = buildSurfaces(scene.level);
    scene.timings.add("outside", since(t0));
  }
  t0 = Clock::now();
  scene.patches = buildPatches(scene.level, scene.surfaces, settings);
  scene.timings.add("patches", since(t0));
  scene.warnings = scene.level.warnings;
  scene.warnings.insert(scene.warnings.end(), scene.patches.warnings.begin(),
                        scene.patches.warnings.end());
  return scene;
}

// In ShadowMethod's order.
constexpr const char* kShadowMethodNames[] = {"auto", "none", "bsp", "embree"};

const char* toString(ShadowMethod m) { return enumName(m, kShadowMethodNames); }

ShadowMethod parseShadowMethod(const std::string& s) {
  return parseEnum<ShadowMethod>(s, kShadowMethodNames, "shadows");
}

BakePlan makePlan(const Scene& scene, const PlanOptions& o) {
  BakePlan plan;
  planEffects(scene, &plan);
  plan.shadows = planShadows(scene, o, &plan);
  if (plan.shadows.needed && plan.shadows.method == ShadowMethod::None)
    plan.skipped.push_back({"shadow rays", plan.shadows.reason});
  plan.lightmaps = o.lightmaps;
  // With or without texels: the emitters lit per point give the patches their first bounce
  // too, so a bake's patch solution does not depend on --no-lightmaps. --simulate-all: every
  // emitter per point, for checking.
  plan.split = chooseDirectSplit(scene.level, scene.surfaces, scene.patches,
                                 o.simulateAll ? INFINITY : o.texelEmitterBudget, o.emitterPoints);
  if (!o.lightmaps) plan.lightmapsSkipped = "--no-lightmaps: the patch solution only";
  plan.reachability.reason = o.simulateAll ? "--simulate-all: every patch is solved"
                                           : "not checked: every patch is solved";
  return plan;
}

std::unique_ptr<Occluder> makeOccluder(BakePlan* plan, Scene* scene, const PlanOptions& o) {
  const auto t0 = Clock::now();
  std::unique_ptr<Occluder> occ;
  switch (plan->shadows.method) {
    case ShadowMethod::None:
      occ = std::make_unique<NoOccluder>();
      break;
    case ShadowMethod::Bsp: {
      if (!plan->seal.bspExact())
        throw ComputeError(scene->level.path,
                           "--shadows bsp needs a sealed level whose surfaces all have solid "
                           "space behind them, and " +
                               plan->seal.reason + "; use --shadows embree or auto");
      occ = std::make_unique<BspOccluder>(plan->bsp);
      plan->shadows.reason += fmt::format(" (solid BSP with {} nodes, depth {})",
                                          plan->bsp->stats.nodes, plan->bsp->stats.depth);
      break;
    }
    default:
      occ = std::make_unique<EmbreeOccluder>(scene->patches, scene->level.size());
      break;
  }
  useLevelSolids(scene->level, occ.get());
  scene->timings.add("bsp", since(t0));  // Embree's build; the BSP's is the seal check's
  keepSealTree(plan, scene, o);
  return occ;
}

bool needsOccluder(const BakePlan& plan, const Scene& scene) {
  return plan.shadows.needed || emittingPatches(scene.patches) > 0;
}

void keepSealTree(BakePlan* plan, Scene* scene, const PlanOptions& o) {
  scene->timings.add("bsp", plan->seal.seconds);
  plan->seal.seconds = 0.0;  // counted once
  if (!o.saveBsp.empty() && plan->seal.bspExact() && !plan->seal.loaded)
    saveSolidBsp(*plan->bsp, o.saveBsp);
}

void noteDirectLight(BakePlan* plan, const Scene& scene, const std::vector<glm::dvec3>& directH,
                     const PlanOptions& o) {
  bool dark = !o.simulateAll && emittingPatches(scene.patches) == 0;
  for (const glm::dvec3& h : directH) dark = dark && !emits(h);
  plan->nothingEmits = dark;
  if (dark)
    plan->skipped.push_back(
        {"formfactors and solve",
         "nothing emits light, so every B and H is zero (override with --simulate-all)"});
  // bake knows what it does: its entry replaces the generic one.
  std::erase_if(plan->skipped, [](const Skip& k) { return k.name == "interreflection"; });
  plan->noReflection = plan->noReflection && !o.simulateAll;
  if (plan->noReflection && !dark)
    plan->skipped.push_back(
        {"interreflection",
         fmt::format("every reflectance is zero, so only direct light: the emitting patches' rows "
                     "of form factors instead of all {} and no iteration (override with "
                     "--simulate-all)",
                     scene.patches.size())});
}

void planReachability(BakePlan* plan, const Scene& scene, const Occluder* occluder,
                      const PlanOptions& o) {
  ReachabilityPlan& rp = plan->reachability;
  if (o.simulateAll) return;  // the reason says so already
  const SolidBsp* tree = nullptr;
  rp.reason = reachabilityBlocker(scene, *plan, occluder, o, &tree);
  if (!rp.reason.empty()) return;
  rp.result = findReachable(scene.level, scene.patches, *tree, lightPoints(scene.level));
  rp.checked = true;
  const Reachability& r = rp.result;
  rp.reason = r.decided ? r.reason +
                              "; lightmap texels trace no ray to an emitter or light in a region "
                              "their surface does not face"
                        : "not decided, every patch is solved: " + r.reason;
  if (r.decided) {  // sources only light the regions they are in, also where nothing is dark
    plan->regions.surface = surfaceRegions(scene.patches, r);
    plan->regions.patch = r.patchRegions;
    plan->regions.light = r.lightRegions;
  }
  if (plan->cutsPatches())
    plan->skipped.push_back({"unreachable surfaces", unreachableReason(scene, r)});
}

void noteSolution(BakePlan* plan, const Radiosity& r, const PlanOptions& o) {
  if (r.method != SolverMethod::Progressive || plan->nothingEmits || plan->noReflection ||
      r.energy.escaped == glm::dvec3(0.0))
    return;
  const double escaped = r.energy.escaped.x + r.energy.escaped.y + r.energy.escaped.z;
  const double emitted = r.energy.emitted.x + r.energy.emitted.y + r.energy.emitted.z;
  plan->effects.push_back(
      fmt::format("escape: {:.1f}% of the emitted light leaves the level (energy.escaped); {}",
                  100.0 * escaped / std::max(eps::kTinyPositive, emitted),
                  o.simulateAll ? "the tolerance counts all unshot light (--simulate-all)"
                                : "the tolerance counts only unshot light that can still land "
                                  "(solver.absorbable_unshot_fraction)"));
}

}  // namespace baker
