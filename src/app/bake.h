// `baker bake` and `baker compare`: the pipeline from a level to a radiosity solution and its
// report (SPEC.md report.json), lightmaps and their files.
#pragma once
#include <nlohmann/json.hpp>
#include <ostream>
#include <string>

#include "hemicube/hemicube.h"
#include "lightmap/lightmap.h"
#include "patch/patch.h"
#include "solver/solver.h"

namespace baker {

struct BakeSettings {
  std::string level;
  std::string outDir;  // empty: no files
  PatchSettings patch;
  FormFactorSettings formFactors;
  SolverSettings solver;
  std::string shadows = "auto";  // bsp | embree | auto (bsp when the level is closed)
  std::string saveBsp, loadBsp;  // write the built tree / use a saved one instead of building
  bool simulateAll = false;      // run every stage even where the plan would skip it
  bool quiet = false;
  bool lightmaps = true;  // bake texels (and, with outDir, write the images and .glb)
  LightmapSettings lightmap;
  double exposure = 0.0;               // tone mapping of PNGs and the .glb; 0 = automatic
  bool perSurface = false;             // also one EXR + PNG per surface
  std::string quality = "production";  // the preset the defaults came from (reported)
};

// Runs load -> surfaces -> patches -> punctual lights -> solve -> lightmaps; returns
// report.json's object and, when outDir is given, writes it with the lightmap files there
// (each atomically).
// What a sweep needs beyond the report: the surfaces and the texels.
struct BakeArtifacts {
  Surfaces surfaces;
  Lightmaps maps;
};
nlohmann::json runBake(const BakeSettings& settings, std::ostream& err,
                       BakeArtifacts* keep = nullptr);

// `baker sweep`: one axis per --vary NAME=V1,V2,...; every combination is baked (no files),
// and each is compared with the finest combination (largest hemicube-res, samples, supersample,
// emitter-points; smallest patch-size, tolerance, texel-size): node radiosity B (max and mean
// relative error over nodes and channels) and lightmap texels (H at fixed probe points on every
// surface, bilinear, RMS and max relative error), with the time of each phase. Writes sweep.json
// and sweep.svg (error against time) into outDir when one is given.
struct SweepAxis {
  std::string name;
  std::vector<double> values;
};
// Parses NAME=V1,V2,...; throws UsageError naming what is wrong (unknown name, bad number).
SweepAxis parseSweepAxis(const std::string& spec);
nlohmann::json runSweep(const BakeSettings& base, const std::vector<SweepAxis>& axes,
                        std::ostream& err);
void printSweepSummary(const nlohmann::json& report, std::ostream& out);

// Both solvers on the same patches and form factors (SPEC.md `compare`); writes the report and
// convergence.svg into outDir when one is given.
nlohmann::json runCompare(const BakeSettings& settings, std::ostream& err);

// One-paragraph human summary of a bake or compare report.
void printBakeSummary(const nlohmann::json& report, std::ostream& out);
void printCompareSummary(const nlohmann::json& report, std::ostream& out);

}  // namespace baker
