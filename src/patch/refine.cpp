// Error-driven refinement of grid cells (refine.h).
#include "patch/refine.h"

#include <algorithm>
#include <cmath>

#include "common/colour.h"

namespace baker {
namespace {

constexpr int kMaxSplit = 4;  // 16 patches per cell of the patch size's grid at most

}  // namespace

Refinement chooseRefinement(const Patches& P, const std::vector<glm::dvec3>& H,
                            const std::vector<glm::dvec3>& Hdirect,
                            const std::vector<double>& share,
                            const std::vector<std::vector<uint8_t>>& cellSplit, size_t firstPatches,
                            const RefinementSettings& settings) {
  const size_t surfaces = P.gridSize.size();
  Refinement out;
  out.jump.assign(surfaces, 0.0);
  out.surfaceCells.assign(surfaces, 0);
  out.cellSplit.resize(surfaces);
  // Channel sums of the exposed indirect H; -1 for a patch wholly inside a solid (nothing sees it).
  std::vector<double> indirect(P.size());
  {
    const std::vector<glm::dvec3> exposed = exposedIndirect(P, H, Hdirect, share);
    for (PatchId p = 0; p < P.size(); ++p)
      indirect[p] = !share.empty() && !(share[p] > 0.0) ? -1.0 : sum3(exposed[p]);
  }
  double levelSum = 0.0, levelArea = 0.0;
  for (PatchId p = 0; p < P.size(); ++p) {
    levelSum += P.area[p] * std::max(0.0, indirect[p]);
    levelArea += P.area[p];
  }
  const double levelMean = levelArea > 0.0 ? levelSum / levelArea : 0.0;
  struct Candidate {
    double jump;
    SurfaceId surface;
    size_t cell;  // in the surface's coarse grid
  };
  std::vector<Candidate> candidates;
  for (size_t s = 0; s < surfaces; ++s) {
    const int K = P.gridFactor[s];
    const glm::ivec2 g = P.gridSize[s], coarse = g / K;
    std::vector<uint8_t>& split = out.cellSplit[s];
    split = s < cellSplit.size() && !cellSplit[s].empty()
                ? cellSplit[s]
                : std::vector<uint8_t>(size_t(coarse.x) * coarse.y, 1);
    double sum = 0.0, area = 0.0;
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1]; ++p)
      if (indirect[p] >= 0.0) {
        sum += P.area[p] * indirect[p];
        area += P.area[p];
      }
    const double mean = area > 0.0 ? std::max(sum / area, 0.01 * levelMean) : 0.0;
    if (!(mean > 0.0)) continue;
    const PatchId* cell = &P.cellPatch[P.cellOffsets[s]];
    std::vector<double> worst(split.size(), 0.0);  // per coarse cell
    auto compare = [&](int x0, int y0, int x1, int y1) {
      const PatchId a = cell[size_t(y0) * g.x + x0], b = cell[size_t(y1) * g.x + x1];
      if (a == kInvalidPatch || b == kInvalidPatch || a == b) return;
      if (indirect[a] < 0.0 || indirect[b] < 0.0) return;
      const double j = std::abs(indirect[a] - indirect[b]) / mean;
      out.jump[s] = std::max(out.jump[s], j);
      for (const glm::ivec2 c : {glm::ivec2(x0, y0) / K, glm::ivec2(x1, y1) / K}) {
        double& w = worst[size_t(c.y) * coarse.x + c.x];
        w = std::max(w, j);
      }
    };
    for (int y = 0; y < g.y; ++y)
      for (int x = 0; x < g.x; ++x) {
        if (x + 1 < g.x) compare(x, y, x + 1, y);
        if (y + 1 < g.y) compare(x, y, x, y + 1);
      }
    for (size_t c = 0; c < split.size(); ++c)
      if (worst[c] > settings.threshold) {
        ++out.cellsAbove;
        if (split[c] < kMaxSplit) candidates.push_back({worst[c], SurfaceId(s), c});
      }
  }
  std::sort(candidates.begin(), candidates.end(),
            [](const Candidate& a, const Candidate& b) { return a.jump > b.jump; });
  double patches = double(P.size());
  const double budget = settings.maxGrowth * double(firstPatches);
  for (const Candidate& c : candidates) {
    uint8_t& sp = out.cellSplit[c.surface][c.cell];
    const double grown = double(4 * sp * sp - sp * sp);  // sp^2 patches become (2 sp)^2
    if (patches + grown > budget) continue;
    patches += grown;
    sp = uint8_t(2 * sp);
    ++out.cellsRefined;
    ++out.surfaceCells[c.surface];
  }
  return out;
}

}  // namespace baker
