// The bake and compare pipelines: run the stages in order and time each (SPEC.md timings_s).
// Progressive refinement computes its rows on demand; the solver reports the wall time of those
// row computations, which is the form-factor phase.
#include "pipeline/pipeline.h"

#include <fmt/format.h>
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>
#include <tuple>

#include "bspray/leakfile.h"
#include "common/atomic_file.h"
#include "common/check.h"
#include "common/colour.h"
#include "common/error.h"
#include "common/numeric.h"
#include "light/light.h"

namespace baker {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void checkFinite(const Radiosity& r, const std::string& file) {
  for (size_t i = 0; i < r.B.size(); ++i)
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(r.B[i][c]) || !std::isfinite(r.H[i][c]))
        throw InvariantError(fmt::format("{}: the {} solution has a non-finite value at patch {}",
                                         file, toString(r.method), i));
}

// `patches`: how many the matrix spans (the reachable ones in a bake, issue 7).
void checkMatrixMemory(const BakeSettings& s, const Scene& scene, size_t patches) {
  const double limit =
      s.solver.maxMatrixBytes > 0 ? s.solver.maxMatrixBytes : defaultMatrixMemoryLimit();
  const double need = matrixBytesUpperBound(patches);
  if (need > limit)
    throw ComputeError(scene.level.path,
                       fmt::format("the full form-factor matrix for {} patches may need up to "
                                   "{:.2f} GB, over {} {:.2f} GB; use a larger {}, raise the "
                                   "limit, or use {} progressive",
                                   patches, need / 1e9, settingName("max_matrix_memory"),
                                   limit / 1e9, settingName("patch_size"), settingName("solver")));
}

template <class T>
std::vector<T> gather(const std::vector<T>& v, const std::vector<PatchId>& oldOf) {
  if (v.empty()) return v;
  std::vector<T> out(oldOf.size());
  for (size_t q = 0; q < oldOf.size(); ++q) out[q] = v[oldOf[q]];
  return out;
}

// The lightmap settings with the bake's seed (the final gather's rays follow --seed, as the
// hemicubes' rotations do).
LightmapSettings lightmapSettings(const BakeSettings& s) {
  LightmapSettings ls = s.lightmap;
  ls.seed = s.formFactors.seed;
  return ls;
}

// A solution over the reachable patches, spread over all of them (the rest exactly 0).
void scatter(Radiosity* r, const std::vector<PatchId>& oldOf, size_t all) {
  for (std::vector<glm::dvec3>* v : {&r->B, &r->H, &r->Hdirect, &r->Hemitters}) {
    std::vector<glm::dvec3> full(all, glm::dvec3(0.0));
    for (size_t q = 0; q < oldOf.size() && q < v->size(); ++q) full[oldOf[q]] = (*v)[q];
    *v = std::move(full);
  }
}

// The front of every computing command: scene, plan, shadow structure, direct light of the
// punctual sources. `bake` false: compare, which runs both solvers whatever the plan's rules.
struct Prepared {
  Scene scene;
  BakePlan plan;
  std::unique_ptr<Occluder> occluder;  // null when nothing needed shadows
  std::vector<glm::dvec3> directH;     // H0 per patch; empty without direct light
  HemicubeEyes eyes;                   // hemicubes on the exposed part of patches in contact
  // With point-sampled emitters (sampleEmitters): the patches as the solvers see them, those
  // emitters' emission zeroed (their first bounce is in directH), and that first bounce alone.
  Patches solvePatches;
  std::vector<glm::dvec3> emitterH;
  double sampledEmitterFlux = 0.0;  // their flux, sum A E over channels
  // A bake with lightmaps: the texels' direct light, computed before the solve, whose sample
  // points give the patches they cover their direct light too (directH and emitterH there).
  std::optional<TexelDirect> texels;
  const Patches& solved() const { return emitterH.empty() ? scene.patches : solvePatches; }
  // Per patch, 1 where the texels give its direct light (empty without texels).
  const std::vector<uint8_t>& texelCovered() const {
    static const std::vector<uint8_t> kNone;
    return texels ? texels->patchCovered : kNone;
  }
};

// Sub-points per patch for direct light: a 2 x 2 grid, taken again on 4 x 4 where the four
// disagree by more than half of the brightest (a shadow's edge across the patch): the patch's
// mean of the light at points, as texels take it per sample. Against the path tracer at 0.02%
// standard error, the Cornell box's worst node is 0.26% with 2 x 2, 0.19% with 4 x 4 everywhere,
// 0.29% with this rule (its floor +0.10%: the three differ by the quadrature of the lamp's
// falloff, within 0.2%). On pandora the rule costs 4.1 s where 2 x 2 costs 2.4 s and 4 x 4 7.6 s,
// for a node median against the path tracer of 4.5% (2 x 2: 5.05%, 4 x 4: 4.3%) and a 90th
// percentile of 13.5% (14.9%, 13.6%); docs/measurements.md.
constexpr int kDirectSamplesPerPatch = 4;
constexpr int kDirectRefinedPerPatch = 16;

// The emitters the split lights per point (texels, and here patches): their first bounce onto
// every patch by the same sources the texels use (Lambert's contour integral over the emitter's
// patches times the visible share of points on them), added to directH, in place of their
// hemicube rows. A hemicube sees a small emitter as a few hundred pixels whose count moves with
// the rotation: the Cornell box's floor patches took the lamp's light 2-3% off each, and every
// bounce after inherited it. Where nothing occludes the contour integral is exact, so a
// closed room's direct light still sums to the emitted flux at every point.
// `reachable` (per patch, may be empty): patches outside it get none (the solution leaves them
// exactly 0, and the energy must not count light landing there).
void sampleEmitters(const BakeSettings& s, const RunContext& ctx, const SourceRegions& regions,
                    const std::vector<uint8_t>& reachable, Prepared* p) {
  const std::vector<uint8_t>& mark = p->plan.split.texelEmitter;
  if (!p->occluder || std::find(mark.begin(), mark.end(), 1) == mark.end()) return;
  const auto t0 = Clock::now();
  const Patches& P = p->scene.patches;
  const std::vector<uint8_t>& covered = p->texelCovered();
  p->emitterH = patchEmitterIrradiance(
      p->scene.level, p->scene.surfaces, P, p->plan.split, regions, s.lightmap.emitterPoints,
      *p->occluder, kDirectSamplesPerPatch, kDirectRefinedPerPatch, ctx.threads, covered);
  for (PatchId i = 0; i < covered.size(); ++i)
    if (covered[i]) p->emitterH[i] = p->texels->patchCarried[i];
  for (PatchId i = 0; i < P.size() && !reachable.empty(); ++i)
    if (!reachable[i]) p->emitterH[i] = glm::dvec3(0.0);
  if (p->directH.empty()) p->directH.assign(P.size(), glm::dvec3(0.0));
  for (PatchId i = 0; i < P.size(); ++i) p->directH[i] += p->emitterH[i];
  p->solvePatches = P;
  for (PatchId i = 0; i < P.size(); ++i)
    if (mark[i]) {
      p->sampledEmitterFlux += P.area[i] * sum3(P.emission[i]);
      p->solvePatches.emission[i] = glm::dvec3(0.0);
    }
  p->scene.timings.add("lights", since(t0));
}

// After the solve: the point-sampled emitters' own emission back into their B, and the energy
// as SPEC.md counts it (emitted: sum A E over every emitter; the solvers counted those
// emitters' light where it landed, sum A H), so what left an open level directly is escaped.
void restoreEmitters(const Prepared& p, Radiosity* r) {
  if (p.emitterH.empty()) return;
  const Patches& P = p.scene.patches;
  for (PatchId i = 0; i < P.size(); ++i) {
    if (p.plan.split.texelEmitter[i]) {
      r->B[i] += P.emission[i];
      r->energy.emitted += P.area[i] * P.emission[i];
    }
    r->energy.emitted -= P.area[i] * p.emitterH[i];
  }
  r->energy.escaped = r->energy.emitted - r->energy.absorbed - r->energy.unshot;
}

// What a Prepared is for: compare (both solvers over every patch), a refined bake's solve that
// only says where to split (its patches are made anew after it, so texels would be wasted), or
// the bake's own solve.
enum class Purpose { Compare, Indicator, Bake };

// Everything after the patches: plan, shadow structure, contact eyes; for a bake its
// reachability and, for its own solve with lightmaps, the texels' direct light; the patches'
// direct light of punctual sources, and for a bake of the texel emitters (sampleEmitters).
Prepared prepareFrom(Scene scene, const BakeSettings& s, const RunContext& ctx,
                     const PlanOptions& options, Purpose purpose) {
  const bool bake = purpose != Purpose::Compare;
  Prepared p{std::move(scene), {}, nullptr, {}, {}, {}, {}, 0.0, std::nullopt};
  p.plan = makePlan(p.scene, options);
  // Also without shadow rays: a bake with --no-lightmaps once skipped the contact eyes and
  // solved another answer (Cornell's short block 0.9% darker than with lightmaps).
  if (needsOccluder(p.plan, p.scene))
    p.occluder = makeOccluder(&p.plan, &p.scene, options);
  else
    keepSealTree(&p.plan, &p.scene, options);  // its time, and --save-bsp
  if (p.occluder && p.occluder->canBlock()) {
    const auto t0 = Clock::now();
    p.eyes = exposedEyes(p.scene.patches, *p.occluder, s.formFactors.samples, ctx.threads);
    p.scene.timings.add("contact", since(t0));
  }
  if (bake) {
    planReachability(&p.plan, p.scene, p.occluder.get(), options);
    const Reachability& reach = p.plan.reachability.result;
    if (reach.decided) p.scene.timings.add("portals", reach.seconds);
  }
  if (purpose == Purpose::Bake && s.lightmaps && p.occluder) {
    const auto t0 = Clock::now();
    p.texels = lightTexelsDirect(p.scene.level, p.scene.surfaces, p.scene.patches, *p.occluder,
                                 p.eyes.share, p.plan.split, p.plan.regions, s.lightmap, ctx);
    p.scene.timings.add("lightmaps", since(t0));
  }
  if (describeLevelLights(p.scene.level).count > 0) {
    const auto t0 = Clock::now();
    const std::vector<uint8_t>& covered = p.texelCovered();
    p.directH =
        patchDirectIrradiance(p.scene.level, p.scene.patches, *p.occluder, kDirectSamplesPerPatch,
                              kDirectRefinedPerPatch, ctx.threads, covered);
    for (PatchId i = 0; i < covered.size(); ++i)
      if (covered[i]) p.directH[i] = p.texels->patchOther[i];
    p.scene.timings.add("lights", since(t0));
  }
  if (bake) {
    noteDirectLight(&p.plan, p.scene, p.directH, options);
    const bool cut = p.plan.cutsPatches();
    sampleEmitters(s, ctx, p.plan.regions,
                   cut ? p.plan.reachability.result.reachable : std::vector<uint8_t>{}, &p);
  }
  return p;
}

Prepared prepare(const BakeSettings& s, const RunContext& ctx, const PlanOptions& options,
                 Purpose purpose) {
  Scene scene = prepareScene(s.level, s.patch, s.wads);
  for (const std::string& w : scene.warnings) ctx.warning(w);
  return prepareFrom(std::move(scene), s, ctx, options, purpose);
}

// Visibility for the hierarchical solver's links: the plan's occluder where it says nothing can
// shadow, else Embree (random segments between patches, where it is 2-2.5x the BSP's rate:
// bench/bsp_bench), made into `own`.
const Occluder& linkOccluder(const Prepared& prep, std::unique_ptr<Occluder>* own) {
  if (prep.occluder && !prep.occluder->canBlock()) return *prep.occluder;
  *own = std::make_unique<EmbreeOccluder>(prep.scene.patches, prep.scene.level.size());
  useLevelSolids(prep.scene.level, own->get());
  return **own;
}

// The contact eyes for the hierarchical solver's links: the plan's where it made them, else made
// here into `own` (without lights or lightmaps the plan shoots no shadow rays and makes none, but
// the links still need to know which patches lie inside a solid).
const HemicubeEyes* linkEyes(const Patches& SP, const Occluder& occ, const FormFactorSettings& fs,
                             unsigned threads, HemicubeEyes* own) {
  if (fs.eyes || !occ.canBlock()) return fs.eyes;
  *own = exposedEyes(SP, occ, fs.samples, threads);
  return own->points.empty() ? nullptr : own;
}

// Per patch, per channel: |B - B_gs| / max(|B_gs|, floor), the floor 1e-9 of the largest B so
// that black patches do not divide by zero; the largest and the mean over patches.
std::pair<double, double> relativeDifference(const Radiosity& r, const Radiosity& gs) {
  double maxB = 0.0;
  for (const glm::dvec3& b : gs.B) maxB = std::max({maxB, b.x, b.y, b.z});
  const double floor = std::max(eps::kTinyPositive, eps::kCompareFloor * maxB);
  double worst = 0.0, sum = 0.0;
  for (size_t p = 0; p < gs.B.size(); ++p) {
    double rel = 0.0;
    for (int ch = 0; ch < 3; ++ch)
      rel = std::max(rel,
                     std::abs(r.B[p][ch] - gs.B[p][ch]) / std::max(std::abs(gs.B[p][ch]), floor));
    worst = std::max(worst, rel);
    sum += rel;
  }
  return {worst, gs.B.empty() ? 0.0 : sum / double(gs.B.size())};
}

// Form factors and solve over `SP` (the patches light can reach), as the plan says.
Radiosity solve(const BakeSettings& s, const RunContext& ctx, const Prepared& prep,
                const Patches& SP, const std::vector<glm::dvec3>& directH, const HemicubeEyes& eyes,
                SolverSettings solverSettings, double* ffSeconds) {
  const Scene& scene = prep.scene;
  FormFactorSettings fs = s.formFactors;
  fs.eyes = eyes.points.empty() ? nullptr : &eyes;
  Radiosity r;
  if (prep.plan.nothingEmits) {
    r.method = s.solver.method;
    r.B.assign(SP.size(), glm::dvec3(0.0));
    r.H = r.Hdirect = r.Hemitters = r.B;
    r.converged = true;
    r.history.push_back({0, 0.0, 0.0});
    return r;
  }
  if (!prep.plan.noReflection && s.solver.method == SolverMethod::GaussSeidel) {
    checkMatrixMemory(s, scene, SP.size());
    FormFactorMatrix F =
        computeFormFactorMatrix(SP, fs, scene.level.size(), ctx.threads, ctx.phase("form factors"));
    balanceReciprocity(SP, &F, eps::kBalanceTolerance, eyes.share, ctx.threads);
    *ffSeconds = F.seconds + F.balanceSeconds;
    return solveGaussSeidel(SP, F, directH, solverSettings, ctx.phase("solve"));
  }
  if (!prep.plan.noReflection && s.solver.method == SolverMethod::Hierarchical) {
    std::unique_ptr<Occluder> own;
    const Occluder& occ = linkOccluder(prep, &own);
    HemicubeEyes ownEyes;
    r = solveHierarchical(SP, occ, linkEyes(SP, occ, fs, ctx.threads, &ownEyes), directH,
                          solverSettings, ctx.threads, fs.seed, ctx.phase("solve"));
    *ffSeconds = r.rowSeconds;
    return r;
  }
  // Issue 7: with every reflectance zero nothing is reflected, so B = E and H is one bounce from
  // the emitters: the rows of the emitting patches only (progressive refinement stops after
  // shooting each once), never the full matrix, whichever solver was asked for.
  if (prep.plan.noReflection) solverSettings.method = SolverMethod::Progressive;
  std::unique_ptr<FormFactorEngine> engine =
      makeFormFactorEngine(SP, fs, scene.level.size(), ctx.threads);
  // Every reflectance zero: nothing is gathered, so reciprocity cannot change the answer.
  const bool balance = solverSettings.balanceRows && !prep.plan.noReflection;
  FormFactorMatrix rows;
  r = solveProgressive(SP, *engine, directH, solverSettings, ctx.phase("solve"),
                       balance ? &rows : nullptr);
  if (solverSettings.balanceRows && !balance) r.balance.reason = "every reflectance is zero";
  r = balanceShotRows(SP, std::move(rows), directH, solverSettings, eyes.share, ctx.threads,
                      std::move(r));
  *ffSeconds = r.rowSeconds;
  return r;
}

// The solve over the reachable patches (prepareFrom found them), scattered back over all of them.
Radiosity solveReachable(const BakeSettings& s, const RunContext& ctx, Prepared& prep) {
  Scene& scene = prep.scene;
  const Reachability& reach = prep.plan.reachability.result;
  const bool cut = prep.plan.cutsPatches();
  SolverSettings solverSettings = s.solver;
  // Hdirect: the emitters the texels recompute (and every emitter when no split was made).
  solverSettings.directEmitters = prep.plan.split.texelEmitter;
  // Issue 7, open levels: the tolerance counts only light that can still land somewhere.
  solverSettings.absorbableTolerance = !s.simulateAll;
  solverSettings.sampledEmitterFlux = prep.sampledEmitterFlux;
  std::vector<PatchId> oldOf;
  Patches reachable;
  std::vector<glm::dvec3> directH = prep.directH;
  if (cut) {
    reachable = subsetPatches(prep.solved(), reach.reachable, &oldOf);
    directH = gather(prep.directH, oldOf);
    solverSettings.directEmitters = gather(prep.plan.split.texelEmitter, oldOf);
  }
  const auto t0 = Clock::now();
  double ffSeconds = 0.0;
  HemicubeEyes cutEyes;
  if (cut) {
    cutEyes.points = gather(prep.eyes.points, oldOf);
    cutEyes.share = gather(prep.eyes.share, oldOf);
  }
  Radiosity r = solve(s, ctx, prep, cut ? reachable : prep.solved(), directH,
                      cut ? cutEyes : prep.eyes, solverSettings, &ffSeconds);
  if (cut) scatter(&r, oldOf, scene.patches.size());
  restoreEmitters(prep, &r);
  checkFinite(r, scene.level.path);
  scene.timings.add("formfactors", ffSeconds);
  scene.timings.add("solve", since(t0) - ffSeconds);
  return r;
}

// What the final solve's jumps say, as the plan reports it (refine.h).
void noteRefinement(const Prepared& prep, const Refinement& last, const RefinementSettings& rs,
                    RefinementPlan* out) {
  const Scene& scene = prep.scene;
  out->patches = scene.patches.size();
  out->aboveThreshold = last.cellsAbove;
  for (size_t k = 0; k < last.jump.size(); ++k)
    if (last.jump[k] > out->worstJump) {
      out->worstJump = last.jump[k];
      out->worstNode = scene.level.nodes[scene.surfaces.surfaces[k].node].name;
    }
  const std::string worst =
      out->worstJump > 0.0
          ? fmt::format("up to {:.0f}% on '{}'", 100.0 * out->worstJump, out->worstNode)
          : "none";
  if (!out->refined.empty()) {
    out->reason = fmt::format(
        "{} grid cell(s) on {} surface(s) split in {} pass(es), {} -> {} patches: the indirect "
        "light jumped there between neighbouring patches by more than {:g} of its surface's "
        "mean; jumps now {}",
        out->cellsRefined, out->refined.size(), out->passesRun, out->firstPatches, out->patches,
        rs.threshold, worst);
  } else if (out->aboveThreshold == 0) {
    out->reason = fmt::format(
        "no surface's indirect light jumps between neighbouring patches by more than {:g} of its "
        "mean ({})",
        rs.threshold, worst);
  } else if (rs.passes == 0) {
    out->reason = fmt::format(
        "off ({} 0): in {} grid cell(s) the indirect light jumps between neighbouring patches "
        "by more than {:g} of its surface's mean ({}), so texels near contact and corners there "
        "are coarse; {} 1 splits them and solves again",
        settingName("refine"), out->aboveThreshold, rs.threshold, worst, settingName("refine"));
  } else {
    out->reason = fmt::format(
        "{} grid cell(s) above {:g} ({}) were not split: they are at 4 x 4 already, or more "
        "would pass {:g} times the first solve's {} patches",
        out->aboveThreshold, rs.threshold, worst, rs.maxGrowth, out->firstPatches);
  }
}

// A solve that only says where to refine (every one before the last of a refined bake): its
// jumps need the indirect light to a few percent, not the answer to 1e-4, so hemicubes of at
// most 64 pixels and a tolerance of at most 1e-3. Cornell, --refine 1: 1.51 s against 1.70 s with
// the full first solve, texel p95 3.60% against 3.64% (docs, "Error-driven refinement"). A bake
// where nothing needs splitting then solves once more at the full settings.
BakeSettings indicatorSettings(const BakeSettings& s) {
  BakeSettings c = s;
  c.formFactors.resolution = std::min(c.formFactors.resolution, 64);
  c.solver.tolerance = std::max(c.solver.tolerance, 1e-3);
  return c;
}

// The solve, with error-driven refinement (patch/refine.h) when asked: after a solve, the grid
// cells where the indirect light jumps between neighbouring patches are split and the level is
// solved again, up to `passes` times. The level, its surfaces and the seal stay; the patches and
// all after them are made anew (the plan's split and regions, the shadow structure's patches, the
// contact eyes).
Radiosity solveRefined(const BakeSettings& s, const RunContext& ctx, const PlanOptions& options,
                       Prepared* prep) {
  const RefinementSettings& rs = s.refinement;
  bool cheap = rs.passes > 0;
  Radiosity solution = solveReachable(cheap ? indicatorSettings(s) : s, ctx, *prep);
  RefinementPlan record;
  record.passes = rs.passes;
  record.threshold = rs.threshold;
  record.firstPatches = prep->scene.patches.size();
  std::vector<std::vector<uint8_t>> split;
  Refinement last;
  for (int pass = 0;; ++pass) {
    last = chooseRefinement(prep->scene.patches, solution.H, solution.Hdirect, prep->eyes.share,
                            split, record.firstPatches, rs);
    if (pass >= rs.passes || last.cellsRefined == 0) {
      if (cheap) {  // nothing to split: the same patches, prepared for the bake's own solve
        *prep = prepareFrom(std::move(prep->scene), s, ctx, options, Purpose::Bake);
        solution = solveReachable(s, ctx, *prep);
      }
      break;
    }
    for (SurfaceId k = 0; k < last.surfaceCells.size(); ++k) {
      if (last.surfaceCells[k] == 0) continue;
      auto at = std::find_if(record.refined.begin(), record.refined.end(),
                             [&](const RefinementPlan::Refined& r) { return r.surface == k; });
      if (at == record.refined.end())
        record.refined.push_back(
            {k, prep->scene.level.nodes[prep->scene.surfaces.surfaces[k].node].name, last.jump[k],
             last.surfaceCells[k]});
      else
        at->cells += last.surfaceCells[k];
    }
    record.cellsRefined += last.cellsRefined;
    ++record.passesRun;
    split = last.cellSplit;
    BakeSettings next = s;
    next.patch.cellSplit = split;
    Scene scene;
    scene.level = std::move(prep->scene.level);
    scene.surfaces = std::move(prep->scene.surfaces);
    scene.timings = std::move(prep->scene.timings);
    scene.warnings = std::move(prep->scene.warnings);
    const auto t0 = Clock::now();
    scene.patches = buildPatches(scene.level, scene.surfaces, next.patch);
    scene.timings.add("patches", since(t0));
    for (const std::string& w : scene.patches.warnings)
      if (std::find(scene.warnings.begin(), scene.warnings.end(), w) == scene.warnings.end()) {
        ctx.warning(w);
        scene.warnings.push_back(w);
      }
    cheap = pass + 1 < rs.passes;
    *prep = prepareFrom(std::move(scene), next, ctx, options,
                        cheap ? Purpose::Indicator : Purpose::Bake);
    solution = solveReachable(cheap ? indicatorSettings(next) : next, ctx, *prep);
  }
  noteRefinement(*prep, last, rs, &record);
  if (!record.refined.empty())
    prep->plan.effects.push_back("refinement (" + std::to_string(record.cellsRefined) +
                                 " grid cells split)");
  else if (record.aboveThreshold > 0)
    prep->plan.skipped.push_back({"refinement", record.reason});
  prep->plan.refinement = std::move(record);
  return solution;
}

Lightmaps bakeTexels(const BakeSettings& s, const RunContext& ctx, Prepared& prep,
                     const Radiosity& r) {
  Scene& scene = prep.scene;
  const auto t0 = Clock::now();
  BAKER_CHECK(prep.texels.has_value());
  Lightmaps maps =
      finishLightmaps(std::move(*prep.texels), scene.level, scene.surfaces, scene.patches, r,
                      *prep.occluder, prep.eyes.share, lightmapSettings(s), ctx);
  prep.texels.reset();
  scene.timings.add("lightmaps", since(t0) - maps.gatherSeconds);
  scene.timings.add("gather", maps.gatherSeconds);
  if (maps.gatherRecords)
    prep.plan.effects.push_back(
        fmt::format("final gather at the texels ({} records of {} rays, {} passes)",
                    maps.gatherRecords, maps.gatherRaysPerRecord, s.lightmap.gatherPasses));
  else
    prep.plan.skipped.push_back(
        {"final gather", s.lightmap.gatherRays == 0
                             ? "--gather-rays 0: the texels take the patches' indirect field alone"
                             : "no texel lies wholly inside a surface: the indirect field alone"});
  for (const std::string& w : maps.warnings) {
    ctx.warning(w);
    scene.warnings.push_back(w);
  }
  for (const glm::vec3& h : maps.H)
    if (!std::isfinite(h.x) || !std::isfinite(h.y) || !std::isfinite(h.z) || h.x < 0 || h.y < 0 ||
        h.z < 0)
      throw InvariantError(
          fmt::format("{}: a lightmap texel is negative or not finite", scene.level.path));
  return maps;
}

}  // namespace

double peakMemoryMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) * 1024.0 / 1e6;  // Linux reports kilobytes (KiB)
}

std::vector<NodeSolution> nodeSolutions(const Scene& scene, const Radiosity& r) {
  std::vector<NodeSolution> nodes(scene.level.nodes.size());
  const Patches& P = scene.patches;
  for (PatchId p = 0; p < P.size(); ++p) {
    NodeSolution& n = nodes[P.node[p]];
    n.irradiance += P.area[p] * r.H[p];
    n.radiosity += P.area[p] * r.B[p];
    n.area += P.area[p];
  }
  for (NodeSolution& n : nodes)
    if (n.area > 0) {
      n.irradiance /= n.area;
      n.radiosity /= n.area;
    }
  return nodes;
}

PlanOptions BakeSettings::planOptions() const {
  PlanOptions o;
  o.shadows = shadows;
  o.simulateAll = simulateAll;
  o.lightmaps = lightmaps;
  o.saveBsp = saveBsp;
  o.loadBsp = loadBsp;
  o.texelEmitterBudget = lightmap.texelEmitterBudget;
  o.emitterPoints = lightmap.emitterPoints;
  return o;
}

BakeResult runBakePipeline(const BakeSettings& s, const RunContext& ctx) {
  const auto tStart = Clock::now();
  // The output directory is made (or found unwritable) before any work, not after a long bake.
  if (!s.output.outDir.empty()) makeDirectories(s.output.outDir);
  const PlanOptions options = s.planOptions();
  Prepared prep =
      prepare(s, ctx, options, s.refinement.passes > 0 ? Purpose::Indicator : Purpose::Bake);
  BakeResult result;
  // Before the long part: where light gets out is what a user fixes first.
  if (prep.plan.seal.result.leak && !s.output.outDir.empty())
    result.leakFiles = writeLeakFiles(*prep.plan.seal.result.leak, s.output.outDir);
  result.solution = solveRefined(s, ctx, options, &prep);
  noteSolution(&prep.plan, result.solution, options);
  if (s.lightmaps) result.maps = bakeTexels(s, ctx, prep, result.solution);
  if (s.lightmaps && !s.output.outDir.empty()) {
    const auto tWrite = Clock::now();
    result.files = writeLightmapOutputs(prep.scene.level, prep.scene.surfaces, prep.scene.patches,
                                        result.maps, s.output);
    prep.scene.timings.add("write", since(tWrite));
  }
  result.scene = std::move(prep.scene);
  result.plan = std::move(prep.plan);
  result.seconds = since(tStart);
  result.memoryPeakMb = peakMemoryMb();
  return result;
}

CompareResult runComparePipeline(const BakeSettings& s, const RunContext& ctx) {
  const auto tStart = Clock::now();
  if (!s.output.outDir.empty()) makeDirectories(s.output.outDir);
  PlanOptions options = s.planOptions();
  options.lightmaps = false;
  Prepared prep = prepare(s, ctx, options, Purpose::Compare);
  prep.plan.lightmapsSkipped.clear();  // compare bakes no texels by design, not by request
  prep.plan.reachability.reason = "not checked: compare solves every patch with both solvers";
  sampleEmitters(s, ctx, SourceRegions{}, {}, &prep);
  Scene& scene = prep.scene;
  const Patches& SP = prep.solved();
  checkMatrixMemory(s, scene, SP.size());
  FormFactorSettings fs = s.formFactors;
  fs.eyes = prep.eyes.points.empty() ? nullptr : &prep.eyes;
  FormFactorMatrix F =
      computeFormFactorMatrix(SP, fs, scene.level.size(), ctx.threads, ctx.phase("form factors"));
  balanceReciprocity(SP, &F, eps::kBalanceTolerance, prep.eyes.share, ctx.threads);
  scene.timings.add("formfactors", F.seconds + F.balanceSeconds);
  SolverSettings gsSettings = s.solver, prSettings = s.solver;
  gsSettings.method = SolverMethod::GaussSeidel;
  prSettings.method = SolverMethod::Progressive;
  CompareResult c;
  const auto t0 = Clock::now();
  gsSettings.directEmitters = prSettings.directEmitters = prep.plan.split.texelEmitter;
  prSettings.sampledEmitterFlux = prep.sampledEmitterFlux;
  c.gaussSeidel = solveGaussSeidel(SP, F, prep.directH, gsSettings);
  MatrixRowEngine rows(F);
  c.progressive = solveProgressive(SP, rows, prep.directH, prSettings);
  restoreEmitters(prep, &c.gaussSeidel);
  restoreEmitters(prep, &c.progressive);
  scene.timings.add("solve", since(t0));
  checkFinite(c.gaussSeidel, scene.level.path);
  checkFinite(c.progressive, scene.level.path);
  std::tie(c.maxRelDiff, c.meanRelDiff) = relativeDifference(c.progressive, c.gaussSeidel);
  {
    SolverSettings hrSettings = s.solver;
    hrSettings.method = SolverMethod::Hierarchical;
    std::unique_ptr<Occluder> own;
    const Occluder& occ = linkOccluder(prep, &own);
    const auto tH = Clock::now();
    HemicubeEyes ownEyes;
    hrSettings.directEmitters = prep.plan.split.texelEmitter;
    c.hierarchical = solveHierarchical(SP, occ, linkEyes(SP, occ, fs, ctx.threads, &ownEyes),
                                       prep.directH, hrSettings, ctx.threads, fs.seed);
    restoreEmitters(prep, &c.hierarchical);
    scene.timings.add("hierarchical", since(tH));
    checkFinite(c.hierarchical, scene.level.path);
    std::tie(c.hierarchicalMaxRelDiff, c.hierarchicalMeanRelDiff) =
        relativeDifference(c.hierarchical, c.gaussSeidel);
  }
  c.matrixBytes = F.bytes();
  c.matrixInfo.seconds = F.seconds;
  c.matrixInfo.balanceSeconds = F.balanceSeconds;
  c.matrixInfo.balanceSweeps = F.balanceSweeps;
  c.matrixInfo.reciprocityDefect = F.reciprocityDefect;
  c.scene = std::move(prep.scene);
  c.plan = std::move(prep.plan);
  c.seconds = since(tStart);
  c.memoryPeakMb = peakMemoryMb();
  return c;
}

}  // namespace baker
