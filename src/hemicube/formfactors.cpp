// Shared form-factor machinery: method selection, the full matrix (rows in parallel), sample
// points on patches, hemicube frames, and Lambert's contour integral.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numbers>

#include "common/error.h"
#include "common/polygon2.h"
#include "hemicube/engine_common.h"

namespace baker {

const char* toString(FormFactorMethod m) {
  switch (m) {
    case FormFactorMethod::Hemicube:
      return "hemicube";
    case FormFactorMethod::OSMesa:
      return "osmesa";
    default:
      return "raycast";
  }
}

FormFactorMethod parseFormFactorMethod(const std::string& s) {
  if (s == "hemicube") return FormFactorMethod::Hemicube;
  if (s == "osmesa") return FormFactorMethod::OSMesa;
  if (s == "raycast") return FormFactorMethod::Raycast;
  throw UsageError("unknown form-factor method '" + s + "' (use hemicube, osmesa or raycast)");
}

PatchGeometry::PatchGeometry(const Patches& p, double L) : patches(p), sceneSize(L) {
  center = p.centroid;
  radius.resize(p.size());
  for (PatchId j = 0; j < p.size(); ++j) {
    double r = 0.0;
    for (uint32_t q = p.pieceOffsets[j]; q < p.pieceOffsets[j + 1]; ++q)
      for (uint32_t v = p.vertexOffsets[q]; v < p.vertexOffsets[q + 1]; ++v)
        r = std::max(r, glm::length(p.vertices[v] - center[j]));
    radius[j] = r * (1.0 + 1e-9);  // rounding of the lengths must not cull a touching piece
  }
}

double hashUniform(uint64_t seed, uint64_t a, uint64_t b) {
  auto mix = [](uint64_t z) {
    z += 0x9e3779b97f4a7c15ull;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  };
  const uint64_t h = mix(mix(mix(seed) ^ a) ^ b);
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

HemicubeFrame hemicubeFrame(const glm::dvec3& n, const FormFactorSettings& s, PatchId i,
                            int sample) {
  // Duff, Burgess, Christensen, Hery, Kensler, Liani, Villemin 2017, "Building an orthonormal
  // basis, revisited" (JCGT 6(1)): continuous except at the sign flip, no normalisation needed.
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double bb = n.x * n.y * a;
  glm::dvec3 t(1.0 + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  glm::dvec3 b(bb, sign + n.y * n.y * a, -n.y);
  if (s.rotate) {
    const double angle = 2.0 * std::numbers::pi * hashUniform(s.seed, i, uint64_t(sample));
    const double c = std::cos(angle), sn = std::sin(angle);
    const glm::dvec3 t2 = c * t + sn * b;
    b = glm::cross(n, t2);
    t = t2;
  }
  return {t, b, n};
}

int subSampleGrid(int samples) {
  const int k = int(std::lround(std::sqrt(double(std::max(samples, 1)))));
  if (k * k != samples || k > 16)
    throw UsageError(
        fmt::format("--samples {} must be a square from 1 to 256 (1, 4, 9, 16, ...): "
                    "the hemicubes sit on a k x k sub-grid of each patch",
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
      if (len > best * (1.0 + 1e-9)) {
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

double pointToPolygonFormFactor(const glm::dvec3& x, const glm::dvec3& n, const glm::dvec3* poly,
                                size_t count) {
  // Clip to the half-space in front of x: the contour formula holds only for the visible part.
  std::vector<glm::dvec3> clipped;
  clipped.reserve(count + 2);
  for (size_t k = 0; k < count; ++k) {
    const glm::dvec3& a = poly[k];
    const glm::dvec3& b = poly[(k + 1) % count];
    const double da = glm::dot(a - x, n), db = glm::dot(b - x, n);
    if (da >= 0) clipped.push_back(a);
    if ((da >= 0) != (db >= 0)) clipped.push_back(a + (da / (da - db)) * (b - a));
  }
  // F = 1/(2 pi) sum_k gamma_k (n . (r_k x r_k+1) / |r_k x r_k+1|), gamma the angle between
  // r_k and r_k+1; the sign is fixed by taking the absolute value at the end (either winding).
  double sum = 0.0;
  const size_t m = clipped.size();
  if (m < 3) return 0.0;
  for (size_t k = 0; k < m; ++k) {
    const glm::dvec3 r0 = clipped[k] - x, r1 = clipped[(k + 1) % m] - x;
    const glm::dvec3 c = glm::cross(r0, r1);
    const double cl = glm::length(c);
    if (cl == 0.0) continue;
    const double gamma = std::atan2(cl, glm::dot(r0, r1));
    sum += gamma * glm::dot(n, c) / cl;
  }
  return std::abs(sum) / (2.0 * std::numbers::pi);
}

std::unique_ptr<FormFactorEngine> makeFormFactorEngine(const Patches& patches,
                                                       const FormFactorSettings& s, double L) {
  subSampleGrid(s.samples);  // validates
  switch (s.method) {
    case FormFactorMethod::Hemicube:
      return makeSoftwareHemicube(patches, s, L);
    case FormFactorMethod::OSMesa:
      return makeOsmesaHemicube(patches, s, L);
    default:
      return makeRaycastEngine(patches, s, L);
  }
}

FormFactorMatrix computeFormFactorMatrix(const Patches& patches, const FormFactorSettings& s,
                                         double L, const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<FormFactorEngine> engine = makeFormFactorEngine(patches, s, L);
  const size_t n = patches.size();
  std::vector<FormFactorRow> rows(n);
  FormFactorMatrix m;
  m.back.resize(n);
  parallelFor(
      n, engine->workers(),
      [&](size_t i, unsigned worker) {
        engine->row(PatchId(i), worker, &rows[i]);
        m.back[i] = engine->lastBackfaceFraction(worker);
      },
      progress, 1);
  m.offsets.reserve(n + 1);
  for (const FormFactorRow& r : rows) {
    for (const auto& [j, f] : r) {
      m.columns.push_back(j);
      m.values.push_back(f);
    }
    m.offsets.push_back(m.columns.size());
  }
  m.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return m;
}

}  // namespace baker

namespace baker {

void MatrixRowEngine::row(PatchId i, unsigned, FormFactorRow* out) {
  out->clear();
  for (uint64_t k = m_.offsets[i]; k < m_.offsets[i + 1]; ++k)
    out->push_back({m_.columns[k], m_.values[k]});
  last_ = m_.back.empty() ? 0.0 : m_.back[i];
}

void balanceReciprocity(const Patches& P, FormFactorMatrix* m, double tolerance) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = P.size();
  // Symmetric exchange K_ij = (A_i F_ij + A_j F_ji) / 2, on the union pattern of F and F^T.
  std::vector<std::vector<std::pair<PatchId, double>>> K(n);
  std::vector<double> target(n, 0.0), colsum(n, 0.0);
  for (PatchId i = 0; i < n; ++i)
    for (uint64_t k = m->offsets[i]; k < m->offsets[i + 1]; ++k) {
      const PatchId j = m->columns[k];
      const double x = P.area[i] * m->values[k];
      target[i] += x;
      colsum[j] += x;
      K[i].push_back({j, 0.5 * x});
      K[j].push_back({i, 0.5 * x});
    }
  double defect = 0.0;
  for (PatchId j = 0; j < n; ++j)
    if (target[j] > 0.0) defect = std::max(defect, std::abs(colsum[j] / target[j] - 1.0));
  m->reciprocityDefect = defect;
  for (auto& row : K) {
    std::sort(row.begin(), row.end());
    size_t w = 0;
    for (size_t r = 0; r < row.size(); ++r) {
      if (w > 0 && row[w - 1].first == row[r].first)
        row[w - 1].second += row[r].second;
      else
        row[w++] = row[r];
    }
    row.resize(w);
  }
  // d_i <- sqrt(d_i t_i / (K d)_i): the damped symmetric update converges for matrices with
  // total support (Knight 2008, sec. 5); a patch whose row is empty keeps d = 1.
  std::vector<double> d(n, 1.0), Kd(n);
  int sweeps = 0;
  for (; sweeps < 10000; ++sweeps) {
    double worst = 0.0;
    for (PatchId i = 0; i < n; ++i) {
      double s = 0.0;
      for (const auto& [j, v] : K[i]) s += v * d[j];
      Kd[i] = s;
      if (target[i] > 0.0) worst = std::max(worst, std::abs(d[i] * s / target[i] - 1.0));
    }
    if (worst <= tolerance) break;
    for (PatchId i = 0; i < n; ++i)
      if (target[i] > 0.0 && Kd[i] > 0.0) d[i] = std::sqrt(d[i] * target[i] / Kd[i]);
  }
  // F'_ij = d_i K_ij d_j / A_i.
  FormFactorMatrix out;
  out.offsets.reserve(n + 1);
  for (PatchId i = 0; i < n; ++i) {
    for (const auto& [j, v] : K[i]) {
      out.columns.push_back(j);
      out.values.push_back(d[i] * v * d[j] / P.area[i]);
    }
    out.offsets.push_back(out.columns.size());
  }
  out.back = std::move(m->back);
  out.seconds = m->seconds;
  out.reciprocityDefect = defect;
  out.balanceSweeps = std::max(1, sweeps);
  out.balanceSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  *m = std::move(out);
}

}  // namespace baker
