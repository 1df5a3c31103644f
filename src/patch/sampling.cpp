// Sample points on patches: a k x k sub-grid of each patch, centroids weighted by area (the
// midpoint rule of hemicube sub-sampling, ray-cast form factors, punctual light on patches and
// emitter visibility points in lightmaps).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "common/error.h"
#include "common/numeric.h"
#include "common/polygon2.h"
#include "patch/patch.h"

namespace baker {

int subSampleGrid(int samples) {
  const int k = int(std::lround(std::sqrt(double(std::max(samples, 1)))));
  if (k * k != samples || k > 16)
    throw SettingError("samples", fmt::format("{} must be a square from 1 to 256 (1, 4, 9, 16, "
                                              "...): the hemicubes sit on a k x k sub-grid of "
                                              "each patch",
                                              samples));
  return k;
}

void patchSubSamples(const Patches& P, PatchId p, int k, std::vector<SubSample>* out) {
  out->clear();
  if (k <= 1) {
    out->push_back({P.centroid[p], 1.0});
    return;
  }
  // Frame: the longest edge of the patch's pieces (a cell edge for grid cells), so a full
  // rectangular cell splits into k x k equal sub-cells.
  const glm::dvec3 n = P.normal[p], o = P.centroid[p];
  glm::dvec3 u(0.0);
  double best = 0.0;
  for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q)
    for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
      const uint32_t w = v + 1 < P.vertexOffsets[q + 1] ? v + 1 : P.vertexOffsets[q];
      glm::dvec3 e = P.vertices[w] - P.vertices[v];
      e -= glm::dot(e, n) * n;
      const double len = glm::length(e);
      if (len > best * (1.0 + eps::kLongestEdgeTie)) {
        best = len;
        u = e / len;
      }
    }
  const glm::dvec3 vAxis = glm::cross(n, u);
  std::vector<Polygon2> pieces;
  glm::dvec2 lo(1e300), hi(-1e300);
  for (uint32_t q = P.pieceOffsets[p]; q < P.pieceOffsets[p + 1]; ++q) {
    Polygon2 poly;
    for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v) {
      const glm::dvec3 d = P.vertices[v] - o;
      poly.push_back({glm::dot(d, u), glm::dot(d, vAxis)});
      lo = glm::min(lo, poly.back());
      hi = glm::max(hi, poly.back());
    }
    pieces.push_back(std::move(poly));
  }
  const glm::dvec2 cell = (hi - lo) / double(k);
  Polygon2 work, scratch;
  double total = 0.0;
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i) {
      const glm::dvec2 c0 = lo + glm::dvec2(i, j) * cell, c1 = c0 + cell;
      double area = 0.0;
      glm::dvec2 moment(0.0);
      for (const Polygon2& piece : pieces) {
        work = piece;
        clipToRect(work, {i == 0 ? -INFINITY : c0.x, j == 0 ? -INFINITY : c0.y},
                   {i == k - 1 ? INFINITY : c1.x, j == k - 1 ? INFINITY : c1.y}, scratch);
        if (work.size() < 3) continue;
        const double a = std::abs(polygonArea(work));
        if (a <= 0.0) continue;
        area += a;
        moment += a * polygonCentroid(work, polygonArea(work));
      }
      if (area <= 0.0) continue;
      const glm::dvec2 c = moment / area;
      out->push_back({o + c.x * u + c.y * vAxis, area});
      total += area;
    }
  for (SubSample& s : *out) s.weight /= total;
}

}  // namespace baker
