// `baker formfactors`: reduces the patch matrix to nodes (SPEC.md): F[I][J] is the
// area-weighted average over I's patches of the sum of their form factors to J's patches.
#include <fmt/format.h>

#include <nlohmann/json.hpp>
#include <ostream>

#include "app/info.h"
#include "app/report.h"
#include "hemicube/hemicube.h"

namespace baker {

void printFormFactors(const Scene& scene, const FormFactorSettings& fs, const FormFactorMatrix& m,
                      bool asJson, std::ostream& out) {
  const Patches& P = scene.patches;
  // Only nodes with geometry take part; keep their level order.
  std::vector<int> index(scene.level.nodes.size(), -1);
  std::vector<std::string> names;
  for (PatchId p = 0; p < P.size(); ++p)
    if (index[P.node[p]] < 0) {
      index[P.node[p]] = int(names.size());
      names.push_back(scene.level.nodes[P.node[p]].name);
    }
  const size_t n = names.size();
  std::vector<double> area(n, 0.0), F(n * n, 0.0);
  for (PatchId i = 0; i < P.size(); ++i) {
    const int I = index[P.node[i]];
    area[I] += P.area[i];
    for (uint64_t k = m.offsets[i]; k < m.offsets[i + 1]; ++k)
      F[I * n + index[P.node[m.columns[k]]]] += P.area[i] * m.values[k];
  }
  for (size_t I = 0; I < n; ++I)
    for (size_t J = 0; J < n; ++J) F[I * n + J] = area[I] > 0 ? F[I * n + J] / area[I] : 0.0;

  // How far the midpoint delta form factors summed from 1 before normalisation (issue 3).
  const double rawSumError = fs.method == FormFactorMethod::Raycast
                                 ? 0.0
                                 : makeDeltaFormFactors(fs.resolution).rawSum - 1.0;
  if (asJson) {
    nlohmann::json matrix = nlohmann::json::array();
    for (size_t I = 0; I < n; ++I)
      matrix.push_back(std::vector<double>(F.begin() + I * n, F.begin() + (I + 1) * n));
    nlohmann::json j = {{"scene", sceneJson(scene)},
                        {"formfactors",
                         {{"method", toString(fs.method)},
                          {"resolution", fs.resolution},
                          {"samples", fs.samples},
                          {"rotate", fs.rotate},
                          {"delta_ff_raw_sum_error", rawSumError},
                          {"nodes", names},
                          {"matrix", matrix},
                          {"time_s", m.seconds}}},
                        {"settings", {{"patch_size", P.patchSize}}},
                        {"warnings", scene.warnings}};
    out << j.dump(2) << "\n";
    return;
  }
  out << fmt::format(
      "form factors: {} (resolution {}, {} hemicube{} per patch{}), {} patches, {:.3f} s\n",
      toString(fs.method), fs.resolution, fs.samples, fs.samples == 1 ? "" : "s",
      fs.rotate ? ", rotated" : "", P.size(), m.seconds);
  if (fs.method != FormFactorMethod::Raycast)
    out << fmt::format("delta form factors summed to 1 {:+.3e} before normalisation\n",
                       rawSumError);
  out << "F[row][column]: fraction of the energy leaving the row's node that reaches the "
         "column's\n";
  out << fmt::format("{:<18}", "");
  for (const std::string& name : names) out << fmt::format(" {:>10.10}", name);
  out << fmt::format(" {:>10}\n", "sum");
  for (size_t I = 0; I < n; ++I) {
    out << fmt::format("{:<18.18}", names[I]);
    double sum = 0;
    for (size_t J = 0; J < n; ++J) {
      out << fmt::format(" {:>10.6f}", F[I * n + J]);
      sum += F[I * n + J];
    }
    out << fmt::format(" {:>10.6f}\n", sum);
  }
}

}  // namespace baker
