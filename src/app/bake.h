// `baker bake` and `baker compare`: the pipeline from a level to a radiosity solution and its
// report (SPEC.md report.json). Lightmaps come later (issue 6); the report says so.
#pragma once
#include <ostream>
#include <string>

#include <nlohmann/json.hpp>

#include "hemicube/hemicube.h"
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
};

// Runs load -> surfaces -> patches -> punctual lights -> solve; returns report.json's object
// and writes it (atomically) into outDir when one is given.
nlohmann::json runBake(const BakeSettings& settings, std::ostream& err);

// Both solvers on the same patches and form factors (SPEC.md `compare`); writes the report and
// convergence.svg into outDir when one is given.
nlohmann::json runCompare(const BakeSettings& settings, std::ostream& err);

// One-paragraph human summary of a bake or compare report.
void printBakeSummary(const nlohmann::json& report, std::ostream& out);
void printCompareSummary(const nlohmann::json& report, std::ostream& out);

}  // namespace baker
