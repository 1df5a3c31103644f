// What to simulate, and why: the scene a bake starts from, and the plan made for it.
//
// Every decision that skips work or picks a method is made here, once, with its reason, as a
// value (BakePlan) that info, bake, compare and sweep all print (src/app turns it into text and
// JSON; nothing else decides). The rules, each overridden by `simulateAll`:
//  - nothing emits -> no form factors, no solve, all zeros (B = E + rho H has the unique
//    solution 0 for rho < 1 when E = 0 and no light arrives);
//  - every reflectance zero -> one bounce from the emitters, no interreflection;
//  - no surface can shadow another (a convex room) -> no shadow rays (ShadowMethod::None);
//  - a sealed level (bspray/seal.h: no light reaches the outside through the solid BSP's
//    unsealed portals) -> shadows from the solid BSP when it is exact, and the regions of empty
//    space no light can reach left out of everything (bspray/portals.h); otherwise Embree, and
//    a leaking level's leak path;
//  - which emitters are lit per point (texels, and the patches' first bounce) and which stay
//    in the form factors (light/light.h DirectSplit).
//
// Needs: Level, Surfaces, Patches (a Scene). Gives: BakePlan, and the Occluder it calls for.
#pragma once
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bspray/occluder.h"
#include "bspray/portals.h"
#include "bspray/seal.h"
#include "level/level.h"
#include "light/light.h"
#include "patch/patch.h"
#include "solver/solver.h"
#include "surface/surface.h"

namespace baker {

// Seconds per phase (SPEC.md timings_s), summed when a phase runs more than once.
struct PhaseTimer {
  std::map<std::string, double> seconds;
  void add(const std::string& phase, double s) { seconds[phase] += s; }
  double total() const;
};

// The front of the pipeline: load -> surfaces -> patches, timed.
struct Scene {
  Level level;
  Surfaces surfaces;
  Patches patches;
  PhaseTimer timings;
  std::vector<std::string> warnings;  // level's, then patches', then later stages'
};
Scene prepareScene(const std::string& path, const PatchSettings& settings,
                   const std::vector<std::string>& wads = {});

enum class ShadowMethod : uint8_t { Auto, None, Bsp, Embree };
const char* toString(ShadowMethod m);
ShadowMethod parseShadowMethod(const std::string& s);  // throws SettingError("shadows")

struct PlanOptions {
  ShadowMethod shadows = ShadowMethod::Auto;  // asked for: Auto, Bsp or Embree
  bool simulateAll = false;                   // run every stage even where a rule would skip it
  bool lightmaps = true;                      // texels are baked (they need shadow rays)
  std::string saveBsp, loadBsp;               // write the built tree / use a saved one
  double texelEmitterBudget = 512.0;          // DirectSplit's budget (LightmapSettings)
  int emitterPoints = 4;
};

struct Skip {
  std::string name, reason;
};

struct ShadowPlan {
  ShadowMethod method = ShadowMethod::None;  // never Auto once planned
  bool needed = false;                       // punctual lights or lightmaps trace shadow rays
  std::string reason;
};

struct SealPlan {
  bool checked = false;  // the solid BSP was built (or loaded) and flooded; else reason says why
  bool loaded = false;   // the tree came from --load-bsp (saved sealed and exact)
  std::string reason;
  Seal result;
  double seconds = 0.0;  // tree and flood (the "bsp" phase)
  bool sealed() const { return checked && result.sealed; }
  bool bspExact() const { return sealed() && result.exact; }
};

struct ReachabilityPlan {
  bool checked = false;  // the portal flood ran (method "portals"); else "none", with the reason
  std::string reason;
  Reachability result;
};

// Error-driven refinement of the patches (patch/refine.h) as the bake ran it.
struct RefinementPlan {
  struct Refined {
    SurfaceId surface = 0;
    std::string node;
    double jump = 0.0;   // its largest jump when first refined
    uint64_t cells = 0;  // grid cells split, summed over the passes
  };
  int passes = 0;     // asked for
  int passesRun = 0;  // solves after the first
  double threshold = 0.0;
  uint64_t firstPatches = 0, patches = 0;
  uint64_t cellsRefined = 0;     // summed over the passes
  std::vector<Refined> refined;  // per surface refined
  // On the final solve: the largest jump, where, and how many surfaces are above the threshold.
  double worstJump = 0.0;
  std::string worstNode;
  uint64_t aboveThreshold = 0;  // cells
  std::string reason;
};

struct BakePlan {
  std::vector<std::string> effects;
  std::vector<Skip> skipped;
  ShadowPlan shadows;
  SealPlan seal;
  std::shared_ptr<const SolidBsp> bsp;  // the flooded tree, when seal.checked
  ReachabilityPlan reachability;
  bool nothingEmits = false;     // no emission and no light arrives: every B and H is 0
  bool noReflection = false;     // every reflectance is 0: one bounce from the emitters
  bool lightmaps = false;        // an effect, listed last (after the solve's own effects)
  std::string lightmapsSkipped;  // why not, when they are not baked ("" for compare: by design)
  DirectSplit split;             // with or without lightmaps (the patches' first bounce)
  SourceRegions regions;         // from the reachability check, where it decided
  RefinementPlan refinement;     // set after the solves (bake only)
  // The patches solved (reachability.result.reachable where it left some out).
  bool cutsPatches() const {
    return reachability.result.decided && reachability.result.unreachablePatches > 0;
  }
};

// The plan from the scene alone: effects, the seal check (building the solid BSP unless the
// level is convex or Embree is asked for; loading it with --load-bsp), the shadow method, the
// direct/indirect split. Throws InputError for a saved tree of other geometry.
BakePlan makePlan(const Scene& scene, const PlanOptions& options);

// The shadow structure the plan calls for (building or loading the solid BSP), its build time
// in scene->timings "bsp". Throws ComputeError for --shadows bsp on a level that is not sealed
// or where the BSP is not exact (naming the leak).
std::unique_ptr<Occluder> makeOccluder(BakePlan* plan, Scene* scene, const PlanOptions& options);

// True when the bake needs an occluder: for shadow rays (punctual lights, lightmaps), or, where
// a patch emits, for the form factors' contact test (Occluder::enclosed finds the patches partly
// inside a solid, whose hemicubes then stand on their exposed part).
bool needsOccluder(const BakePlan& plan, const Scene& scene);

// The seal check's time goes to scene->timings "bsp", and --save-bsp writes its tree when it is
// sealed and exact (makeOccluder calls this; so does a bake that traces no shadow ray).
void keepSealTree(BakePlan* plan, Scene* scene, const PlanOptions& options);

// With the direct light of punctual sources known (H0 per patch; empty when there are none):
// nothing emits when no patch emits and H0 is zero everywhere.
void noteDirectLight(BakePlan* plan, const Scene& scene, const std::vector<glm::dvec3>& directH,
                     const PlanOptions& options);

// Issue 7's rule, surfaces no light can reach: the portal flood through `occluder`'s solid BSP,
// or the plan's own tree when `occluder` is null and the level is sealed. Fills plan->reachability,
// the regions and the skip entry.
void planReachability(BakePlan* plan, const Scene& scene, const Occluder* occluder,
                      const PlanOptions& options);

// After the solve: the share of emitted light that escaped an open level, as an effect.
void noteSolution(BakePlan* plan, const Radiosity& solution, const PlanOptions& options);

}  // namespace baker
