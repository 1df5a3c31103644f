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

void patchGaussSamples(const Patches& P, PatchId p, int k, std::vector<SubSample>* out) {
  // Nodes and weights of the k-point Gauss-Legendre rule on [0, 1] (Abramowitz & Stegun 25.4.29).
  static const double kNodes2[2] = {0.5 - 0.28867513459481287, 0.5 + 0.28867513459481287};
  static const double kWeights2[2] = {0.5, 0.5};
  static const double kNodes4[4] = {0.5 - 0.43056815579702629, 0.5 - 0.16999052179242813,
                                    0.5 + 0.16999052179242813, 0.5 + 0.43056815579702629};
  static const double kWeights4[4] = {0.17392742256872693, 0.32607257743127307, 0.32607257743127307,
                                      0.17392742256872693};
  const uint32_t first = P.vertexOffsets[P.pieceOffsets[p]],
                 last = P.vertexOffsets[P.pieceOffsets[p] + 1];
  if ((k != 2 && k != 4) || P.pieceOffsets[p + 1] - P.pieceOffsets[p] != 1 || last - first != 4)
    return patchSubSamples(P, p, k, out);
  // A rectangle: corners a, b, c, d with b - a and d - a at right angles and c = b + d - a.
  const glm::dvec3 a = P.vertices[first], b = P.vertices[first + 1], c = P.vertices[first + 2],
                   d = P.vertices[first + 3];
  const glm::dvec3 e1 = b - a, e2 = d - a;
  const double scale = glm::dot(e1, e1) + glm::dot(e2, e2);
  if (std::abs(glm::dot(e1, e2)) > eps::kRectangleTolerance * scale ||
      glm::dot(c - (b + d - a), c - (b + d - a)) > eps::kRectangleTolerance * scale)
    return patchSubSamples(P, p, k, out);
  const double* nodes = k == 2 ? kNodes2 : kNodes4;
  const double* weights = k == 2 ? kWeights2 : kWeights4;
  out->clear();
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < k; ++i)
      out->push_back({a + nodes[i] * e1 + nodes[j] * e2, weights[i] * weights[j]});
}

}  // namespace baker
