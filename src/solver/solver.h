// The radiosity solvers. B = E + rho H per patch and channel, with H the irradiance: light
// arriving from other patches (sum_j F_ij B_j over the receiver's own row, by reciprocity) plus
// direct light from punctual sources.
//  - Progressive refinement (Cohen, Chen, Wallace & Greenberg 1988, "A progressive refinement
//    approach to fast radiosity image generation"): shoot the patch with the most unshot flux.
//  - Gauss-Seidel over the full matrix (the reference): B_i = E_i + rho_i (H0_i + sum F_ij B_j).
//  - Hierarchical radiosity with clustering (Hanrahan, Salzman & Aupperle 1991; Smits, Arvo &
//    Greenberg 1994): links between nodes of a patch hierarchy, each as coarse as its estimated
//    error allows (hierarchical.cpp).
// Needs: Patches, form factors (an engine for shooting, a matrix for Gauss-Seidel), and the
// direct irradiance H0 of punctual lights. Gives: B and H per patch, the history, and energy.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "hemicube/hemicube.h"

namespace baker {

enum class SolverMethod : uint8_t { Progressive, GaussSeidel, Hierarchical };
const char* toString(SolverMethod m);
SolverMethod parseSolverMethod(const std::string& s);  // throws UsageError

struct SolverSettings {
  SolverMethod method = SolverMethod::Progressive;
  // Progressive: unshot / emitted flux; Gauss-Seidel: max dB / max rho H. 1e-4: at 1e-3 a
  // progressive Cornell box stopped 0.22% short of its converged B (measured), for 4% of the
  // solve on pandora once rows are cached (docs/measurements.md, issue 12).
  double tolerance = 1e-4;
  uint64_t maxIterations = 0;  // 0 = no limit other than convergence (progressive: 100 N)
  bool ambient = true;         // add the Cohen et al. ambient term when stopped unconverged
  double overshoot = 1.0;      // progressive: shoot this times the unshot light (1 = plain)
  double rowCacheBytes = 2e9;  // progressive: keep computed rows up to this much memory
  double maxMatrixBytes = 0;   // Gauss-Seidel (matrix), hierarchical (links): refuse above this
                               // (0 = half the machine's RAM)
  // Hierarchical: a link is refined while its estimated irradiance error exceeds this times its
  // receiver's mean H as last solved (at least this times 1% of the level's mean source
  // radiosity, sum A max(E + rho H0) / sum A).
  double linkTolerance = 0.01;
  // Progressive, open levels: measure the unshot light by what can still land on a surface
  // (each patch's unshot flux times its row's share that hits something, once that row is
  // known), not by what will escape through the openings. A closed level is unaffected.
  bool absorbableTolerance = true;
  // Per patch: 1 where its emission counts as "direct" in Radiosity::Hdirect (the emitters a
  // lightmap recomputes per texel); empty = every emitter.
  std::vector<uint8_t> directEmitters;
  // Progressive: the flux (sum of channels of A E) of emitters whose emission was taken out of
  // the patches because their first bounce is in directH (the pipeline's point-sampled
  // emitters). It counts in what the tolerance is a share of, as SPEC.md's emitted flux: else a
  // bake would stop at 1e-4 of the reflected light alone, a stricter rule than it asks for.
  double sampledEmitterFlux = 0.0;
  // Progressive, once converged: compute the rows of the patches that never shot, balance all
  // rows for reciprocity as Gauss-Seidel does, and finish with Gauss-Seidel sweeps from the shot
  // B (balanceShotRows). Shooting over raw rows solves with the transpose of the receivers'
  // views, whose sums are not 1, so without this a furnace is not uniform and progressive
  // refinement converges to another answer than Gauss-Seidel (issue 12). Off by default: on the
  // Cornell box it moves node B 0.1-0.2% (to Gauss-Seidel's, within 0.007%) for 0.17 s, on
  // pandora it takes 16 s (2,487 Sinkhorn sweeps) and puts the 90th percentile node 22.6% from
  // the path tracer instead of 19.9% (docs/measurements.md).
  bool balanceRows = false;
};

// What balanceShotRows did with a progressive solution's rows.
struct RowBalance {
  bool balanced = false;
  std::string reason;      // why not, when not balanced
  uint64_t rowsShot = 0;   // rows computed while shooting
  uint64_t rowsAdded = 0;  // rows computed for the balance (patches that never shot)
  int balanceSweeps = 0;   // Sinkhorn-Knopp sweeps (balanceReciprocity)
  uint64_t sweeps = 0;     // Gauss-Seidel sweeps from the shot B over the balanced rows
  double change = 0.0;     // largest |B - B_shot| over the largest reflected B
  double seconds = 0.0;    // rows added, balance and sweeps
};

struct HistoryPoint {
  uint64_t iteration;
  double seconds;
  double value;  // unshot fraction (progressive) or residual (Gauss-Seidel)
};

struct Energy {
  glm::dvec3 emitted{0.0};            // sum A E, plus the direct punctual irradiance sum A H0
  glm::dvec3 absorbed{0.0};           // sum A (1 - rho) H, plus what the backs of surfaces absorbed
  glm::dvec3 absorbedBackFaces{0.0};  // the part of `absorbed` that hit single-sided backs
  glm::dvec3 unshot{0.0};             // progressive: still waiting to be shot (0 for Gauss-Seidel)
  glm::dvec3 escaped{0.0};            // emitted - absorbed - unshot: left an open scene
};

struct Radiosity {
  SolverMethod method = SolverMethod::Progressive;
  std::vector<glm::dvec3> B, H;  // per patch, ambient term included when settings.ambient
  // The part of H that came straight from a source: punctual lights (H0) plus one bounce from
  // the emission of the directEmitters, in the solver's own form factors. H - Hdirect is then
  // the light the lightmaps take from the patches; they recompute Hdirect per texel.
  std::vector<glm::dvec3> Hdirect;
  // One bounce from the emission of the other emitters (those not in directEmitters, whose
  // light the lightmaps take from the patches: the final gather leaves it to the field and
  // gathers only reflected light). Zero where every emitter is direct.
  std::vector<glm::dvec3> Hemitters;
  uint64_t iterations = 0;
  bool converged = false;
  double finalValue = 0.0;        // unshot fraction or residual at the end
  double absorbableUnshot = 0.0;  // progressive: unshot flux that can still land, / emitted
  std::vector<HistoryPoint> history;
  double seconds = 0.0;
  double rowSeconds = 0.0;  // progressive: wall time spent computing form-factor rows;
                            // hierarchical: making and refining links
  // Progressive: rows sampled by rays instead of a hemicube (FormFactorSettings::
  // sampledRowShare), and their rays.
  uint64_t sampledRows = 0, sampledRowRays = 0;
  uint64_t links = 0;  // hierarchical: links at the end (exactLinks of them patch to patch)
  uint64_t exactLinks = 0;
  int refinementRounds = 0;     // hierarchical: refine-and-solve rounds
  uint64_t unrefinedLinks = 0;  // hierarchical: links still over the link tolerance at the end
  glm::dvec3 ambient{0.0};      // the ambient exitance added (0 when converged or disabled)
  Energy energy;
  RowBalance balance;  // progressive
};

// Progressive refinement, rows from `engine` (computed when first shot, cached within budget).
// With `rows`: when converged, every row (the missing ones computed now) is moved into it, or it
// is left empty and the solution's balance.reason says why.
Radiosity solveProgressive(const Patches& patches, FormFactorEngine& engine,
                           const std::vector<glm::dvec3>& directH, const SolverSettings& settings,
                           const ProgressFn& progress = {}, FormFactorMatrix* rows = nullptr);

// The end of a progressive solve with settings.balanceRows: `rows` (every row, raw, from
// solveProgressive) balanced for reciprocity with exposed shares `share` (balanceReciprocity),
// then Gauss-Seidel sweeps from shot.B to settings.tolerance. Returns the shot solution itself
// when rows is empty. The result keeps the shots' history and count; B, H, Hdirect and energy
// are the balanced system's, so a furnace is exact and the answer is Gauss-Seidel's.
Radiosity balanceShotRows(const Patches& patches, FormFactorMatrix rows,
                          const std::vector<glm::dvec3>& directH, const SolverSettings& settings,
                          const std::vector<double>& share, unsigned threads, Radiosity shot);

// Gauss-Seidel over a precomputed matrix.
// Starts from `start` (per patch B) when given, else from B = E + rho H0.
Radiosity solveGaussSeidel(const Patches& patches, const FormFactorMatrix& F,
                           const std::vector<glm::dvec3>& directH, const SolverSettings& settings,
                           const ProgressFn& progress = {},
                           const std::vector<glm::dvec3>* start = nullptr);

class Occluder;

// Hierarchical radiosity over a patch hierarchy; visibility by `occluder`, patches in contact
// seen from `eyes` (may be null); random numbers from `seed`. Energy: light reaching the backs
// of surfaces is not tracked (counted as escaped).
Radiosity solveHierarchical(const Patches& patches, const Occluder& occluder,
                            const HemicubeEyes* eyes, const std::vector<glm::dvec3>& directH,
                            const SolverSettings& settings, unsigned threads, uint64_t seed,
                            const ProgressFn& progress = {});

// Emission (sum A E plus the direct punctual irradiance sum A H0) and front-face absorption
// (sum A (1 - rho) H) of a solution; each solver adds back faces and unshot light.
Energy frontBalance(const Patches& patches, const std::vector<glm::dvec3>& directH,
                    const std::vector<glm::dvec3>& H);

// Bytes the full matrix may take for n patches (dense upper bound), and the default limit.
double matrixBytesUpperBound(size_t n);
double defaultMatrixMemoryLimit();

}  // namespace baker
