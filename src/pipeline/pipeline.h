// The whole job as the commands run it, returning typed results (src/app turns them into
// report.json and text): level -> surfaces -> patches -> plan -> shadow structure -> direct
// light of punctual sources -> reachability -> form factors and solve -> lightmaps -> files.
//
// Needs: every stage below it. Gives: BakeResult (bake), CompareResult (both solvers on one
// matrix).
#pragma once
#include <string>
#include <vector>

#include "common/parallel.h"
#include "hemicube/hemicube.h"
#include "lightmap/lightmap.h"
#include "patch/patch.h"
#include "patch/refine.h"
#include "plan/plan.h"
#include "solver/solver.h"

namespace baker {

struct BakeSettings {
  std::string level;
  std::vector<std::string> wads;  // Quake .map: texture WADs instead of the map's "wad" key
  PatchSettings patch;
  RefinementSettings refinement;  // error-driven: solve, refine surfaces, solve again
  FormFactorSettings formFactors;
  SolverSettings solver;
  ShadowMethod shadows = ShadowMethod::Auto;  // bsp | embree | auto (bsp when the level is closed)
  std::string saveBsp, loadBsp;  // write the built tree / use a saved one instead of building
  bool simulateAll = false;      // run every stage even where the plan would skip it
  bool lightmaps = true;         // bake texels (and, with outDir, write the images and .glb)
  LightmapSettings lightmap;
  OutputSettings output;               // output.outDir empty: no files
  std::string quality = "production";  // the preset the defaults came from (reported)

  PlanOptions planOptions() const;
};

// Per node (Level::nodes order; nodes without patches have area 0): area-weighted averages.
struct NodeSolution {
  double area = 0.0;
  glm::dvec3 irradiance{0.0}, radiosity{0.0};  // H and B
};
std::vector<NodeSolution> nodeSolutions(const Scene& scene, const Radiosity& solution);

struct BakeResult {
  Scene scene;  // with every phase's time and every warning
  BakePlan plan;
  Radiosity solution;                  // over all patches (the unreachable ones exactly 0)
  Lightmaps maps;                      // empty without lightmaps
  WrittenFiles files;                  // what went to outDir (nothing without lightmaps or outDir)
  std::vector<std::string> leakFiles;  // leak.pts and leak.gltf, on a leaking level with outDir
  double seconds = 0.0;                // wall time of the whole bake, writing included
  double memoryPeakMb = 0.0;           // the process's peak resident memory at the end (SPEC.md)
};

// The bake. With outDir, its directory is made before any work and the lightmap files are
// written there (each atomically); report.json is the caller's.
BakeResult runBakePipeline(const BakeSettings& settings, const RunContext& ctx);

struct CompareResult {
  Scene scene;
  BakePlan plan;
  Radiosity progressive, gaussSeidel;
  Radiosity hierarchical;       // its own links (not the matrix), same patches, plan and lights
  FormFactorMatrix matrixInfo;  // timings, balancing and size of the shared matrix (no values)
  size_t matrixBytes = 0;
  double maxRelDiff = 0.0, meanRelDiff = 0.0;  // progressive against Gauss-Seidel, per patch,
                                               // over channels
  double hierarchicalMaxRelDiff = 0.0, hierarchicalMeanRelDiff = 0.0;  // against Gauss-Seidel
  double seconds = 0.0;
  double memoryPeakMb = 0.0;
};

// Peak resident memory of this process so far, in MB (10^6 bytes): getrusage's ru_maxrss.
double peakMemoryMb();

// Progressive refinement and Gauss-Seidel on the same patches and balanced form factors, and
// the hierarchical solver on the same patches with its own links.
CompareResult runComparePipeline(const BakeSettings& settings, const RunContext& ctx);

}  // namespace baker
