// Shared form-factor machinery: method selection, the full matrix (rows in parallel), hemicube
// frames, reciprocity balancing.
#include <fmt/format.h>

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <functional>
#include <numbers>

#include "common/enum_names.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/parallel.h"
#include "common/polygon2.h"
#include "common/random.h"
#include "hemicube/engine_common.h"

namespace baker {

// In FormFactorMethod's order.
constexpr const char* kFormFactorMethodNames[] = {"hemicube", "osmesa", "raycast"};

const char* toString(FormFactorMethod m) { return enumName(m, kFormFactorMethodNames); }

FormFactorMethod parseFormFactorMethod(const std::string& s) {
  return parseEnum<FormFactorMethod>(s, kFormFactorMethodNames, "formfactors");
}

PatchGeometry::PatchGeometry(const Patches& p, double L) : patches(p), sceneSize(L) {
  center = p.centroid;
  radius.resize(p.size());
  for (PatchId j = 0; j < p.size(); ++j) {
    double r = 0.0;
    for (uint32_t q = p.pieceOffsets[j]; q < p.pieceOffsets[j + 1]; ++q)
      for (uint32_t v = p.vertexOffsets[q]; v < p.vertexOffsets[q + 1]; ++v)
        r = std::max(r, glm::length(p.vertices[v] - center[j]));
    radius[j] = r * (1.0 + eps::kBoundingRadiusSlack);
  }
}

namespace {
// One splitmix64 step: the golden-ratio increment, then common/random.h's finaliser.
uint64_t mix(uint64_t z) { return Rng::mix(z + 0x9E3779B97F4A7C15ull); }
}  // namespace

double hashUniform(uint64_t seed, uint64_t a, uint64_t b) {
  const uint64_t h = mix(mix(mix(seed) ^ a) ^ b);
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

uint64_t patchStreamKey(const Patches& patches, PatchId i) {
  const glm::dvec3& at = patches.centroid[i];
  return mix(mix(std::bit_cast<uint64_t>(at.x)) ^ std::bit_cast<uint64_t>(at.y)) ^
         std::bit_cast<uint64_t>(at.z);
}

HemicubeFrame hemicubeFrame(const Patches& patches, PatchId i, const FormFactorSettings& s,
                            int sample) {
  const glm::dvec3& n = patches.normal[i];
  // Duff, Burgess, Christensen, Hery, Kensler, Liani, Villemin 2017, "Building an orthonormal
  // basis, revisited" (JCGT 6(1)): continuous except at the sign flip, no normalisation needed.
  const double sign = std::copysign(1.0, n.z);
  const double a = -1.0 / (sign + n.z);
  const double bb = n.x * n.y * a;
  glm::dvec3 t(1.0 + sign * n.x * n.x * a, sign * bb, -sign * n.x);
  glm::dvec3 b(bb, sign + n.y * n.y * a, -n.y);
  if (s.rotate) {
    const double angle =
        2.0 * std::numbers::pi * hashUniform(s.seed, patchStreamKey(patches, i), uint64_t(sample));
    const double c = std::cos(angle), sn = std::sin(angle);
    const glm::dvec3 t2 = c * t + sn * b;
    b = glm::cross(n, t2);
    t = t2;
  }
  return {t, b, n};
}

std::unique_ptr<FormFactorEngine> makeFormFactorEngine(const Patches& patches,
                                                       const FormFactorSettings& s, double L,
                                                       unsigned threads) {
  subSampleGrid(s.samples);  // validates
  const EngineArgs args{patches, s, L, threads};
  switch (s.method) {
    case FormFactorMethod::Hemicube:
      return makeSoftwareHemicube(args);
    case FormFactorMethod::OSMesa:
      return makeOsmesaHemicube(args);
    default:
      return makeRaycastEngine(args);
  }
}

FormFactorMatrix matrixFromRows(std::vector<FormFactorRow>* rows, std::vector<double> back) {
  FormFactorMatrix m;
  m.offsets.reserve(rows->size() + 1);
  for (FormFactorRow& r : *rows) {
    for (const auto& [j, f] : r) {
      m.columns.push_back(j);
      m.values.push_back(f);
    }
    m.offsets.push_back(m.columns.size());
    FormFactorRow().swap(r);
  }
  m.back = std::move(back);
  return m;
}

FormFactorMatrix computeFormFactorMatrix(const Patches& patches, const FormFactorSettings& s,
                                         double L, unsigned threads, const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  std::unique_ptr<FormFactorEngine> engine = makeFormFactorEngine(patches, s, L, threads);
  const size_t n = patches.size();
  std::vector<FormFactorRow> rows(n);
  std::vector<double> back(n);
  parallelFor(
      n, engine->workers(),
      [&](size_t i, unsigned worker) {
        engine->row(PatchId(i), worker, &rows[i]);
        back[i] = engine->lastBackfaceFraction(worker);
      },
      progress, 1);
  FormFactorMatrix m = matrixFromRows(&rows, std::move(back));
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

HemicubeEyes exposedEyes(const Patches& P, const Occluder& occluder, int samples,
                         unsigned threads) {
  constexpr int kContactGrid = 2;
  HemicubeEyes eyes;
  eyes.points.resize(P.size());
  eyes.share.assign(P.size(), 1.0);
  const int k = subSampleGrid(samples);
  parallelFor(P.size(), threads, [&](size_t p, unsigned) {
    std::vector<SubSample> sub;
    patchSubSamples(P, PatchId(p), 4, &sub);
    std::vector<uint8_t> open(sub.size());
    size_t exposed = 0;
    glm::dvec3 centroid(0.0);
    double w = 0.0;
    for (size_t q = 0; q < sub.size(); ++q) {
      open[q] = !occluder.enclosed(sub[q].point, P.normal[p]);
      if (!open[q]) continue;
      ++exposed;
      centroid += sub[q].weight * sub[q].point;
      w += sub[q].weight;
    }
    // Wholly inside a solid (the floor under a block): nothing of it is exposed, so it sees
    // and is seen with no area (the hemicube at its centre sees only back faces either way; the
    // hierarchical solver's links had lit such patches, up to 5% of the floor's B on Cornell).
    if (exposed == 0) {
      eyes.share[p] = 0.0;
      return;
    }
    if (exposed == sub.size()) return;  // the plain grid
    eyes.share[p] = w;
    centroid /= w;
    std::vector<SubSample>& out = eyes.points[p];
    // At least 2 x 2: such a patch lies beside the wall of the solid it is under, so its light
    // leaves at close range, where one point misjudges the share that reaches the wall (a
    // point's form factor to the wall beside it falls convexly with the distance, so the
    // exposed centroid's is below the part's mean). With one eye the Cornell box's blocks came
    // out 0.2% darker by shooting than by Gauss-Seidel; with 2 x 2 within 0.05% of it, for
    // 10% more form-factor time (docs/measurements.md).
    std::vector<SubSample> grid;
    patchSubSamples(P, PatchId(p), std::max(k, kContactGrid), &grid);
    double sum = 0.0;
    for (const SubSample& g : grid)
      if (!occluder.enclosed(g.point, P.normal[p])) {
        out.push_back(g);
        sum += g.weight;
      }
    for (SubSample& g : out) g.weight /= sum;
    if (!out.empty()) return;
    size_t best = 0;
    double bestD = INFINITY;
    for (size_t q = 0; q < sub.size(); ++q) {
      const double d = glm::length(sub[q].point - centroid);
      if (open[q] && d < bestD) {
        bestD = d;
        best = q;
      }
    }
    out = {{sub[best].point, 1.0}};
  });
  return eyes;
}

void balanceReciprocity(const Patches& P, FormFactorMatrix* m, double tolerance,
                        const std::vector<double>& share, unsigned threads) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = P.size();
  auto area = [&](PatchId i) { return share.empty() ? P.area[i] : P.area[i] * share[i]; };
  // Rows go in fixed chunks, so the sums (and the answer) do not depend on the thread count.
  constexpr size_t kChunk = 256;
  const size_t chunks = (n + kChunk - 1) / kChunk;
  auto forChunks = [&](const std::function<void(size_t, size_t)>& body) {
    parallelFor(chunks, threads,
                [&](size_t c, unsigned) { body(c * kChunk, std::min(n, (c + 1) * kChunk)); });
  };
  // X^T in CSR, to find both estimates of each exchange.
  std::vector<uint64_t> tOff(n + 1, 0);
  for (PatchId j : m->columns) ++tOff[j + 1];
  for (size_t i = 0; i < n; ++i) tOff[i + 1] += tOff[i];
  std::vector<PatchId> tCol(m->columns.size());
  std::vector<double> tVal(m->columns.size());
  std::vector<double> target(n, 0.0);
  {
    std::vector<uint64_t> fill(tOff.begin(), tOff.end() - 1);
    for (PatchId i = 0; i < n; ++i)
      for (uint64_t k = m->offsets[i]; k < m->offsets[i + 1]; ++k) {
        const double x = area(i) * m->values[k];
        target[i] += x;
        tCol[fill[m->columns[k]]] = i;
        tVal[fill[m->columns[k]]++] = x;
      }
  }
  double defect = 0.0;
  for (PatchId j = 0; j < n; ++j) {
    double colsum = 0.0;
    for (uint64_t k = tOff[j]; k < tOff[j + 1]; ++k) colsum += tVal[k];
    if (target[j] > 0.0) defect = std::max(defect, std::abs(colsum / target[j] - 1.0));
  }
  // Symmetric exchange K_ij on the union pattern of X and X^T: the two estimates of one exchange
  // integral, a_i F_ij (i's hemicube) and a_j F_ji (j's), each weighted by the inverse of its
  // variance. i's hemicube counts the pixels j covers, about a_j times a constant (its solid
  // angle), and a count's relative error goes as one over its square root, so the weights are
  // a_j and a_i: K_ij = (a_j X_ij + a_i X_ji) / (a_i + a_j). Equal areas give the plain mean; a
  // 1 mm lamp over 0.1 m floor patches, which floor hemicubes hit or miss in a pixel, is
  // estimated from its own hemicube (tests/solver_test.cpp, the tiny lamp). A side that saw
  // nothing of the other is an estimate of zero, not a missing one.
  std::vector<std::vector<std::pair<PatchId, double>>> rows(n);
  forChunks([&](size_t begin, size_t end) {
    std::vector<std::pair<PatchId, double>> entries;
    for (size_t i = begin; i < end; ++i) {
      entries.clear();
      const double ai = area(PatchId(i));
      for (uint64_t k = m->offsets[i]; k < m->offsets[i + 1]; ++k) {
        const PatchId j = m->columns[k];
        const double sum = ai + area(j);
        entries.push_back({j, sum > 0.0 ? area(j) * ai * m->values[k] / sum : 0.0});
      }
      for (uint64_t k = tOff[i]; k < tOff[i + 1]; ++k) {
        const PatchId j = tCol[k];
        const double sum = ai + area(j);
        entries.push_back({j, sum > 0.0 ? ai * tVal[k] / sum : 0.0});
      }
      std::sort(entries.begin(), entries.end());
      std::vector<std::pair<PatchId, double>>& row = rows[i];
      for (const auto& e : entries)
        if (!row.empty() && row.back().first == e.first)
          row.back().second += e.second;
        else
          row.push_back(e);
    }
  });
  std::vector<uint64_t> kOff(n + 1, 0);
  for (size_t i = 0; i < n; ++i) kOff[i + 1] = kOff[i] + rows[i].size();
  std::vector<PatchId> kCol(kOff[n]);
  std::vector<double> kVal(kOff[n]);
  forChunks([&](size_t begin, size_t end) {
    for (size_t i = begin; i < end; ++i) {
      for (size_t r = 0; r < rows[i].size(); ++r) {
        kCol[kOff[i] + r] = rows[i][r].first;
        kVal[kOff[i] + r] = rows[i][r].second;
      }
      std::vector<std::pair<PatchId, double>>().swap(rows[i]);
    }
  });
  // d_i <- sqrt(d_i t_i / (K d)_i): the damped symmetric update converges for matrices with
  // total support (Knight 2008, sec. 5); a patch whose row is empty keeps d = 1.
  std::vector<double> d(n, 1.0), Kd(n), chunkWorst(chunks);
  int sweeps = 0;
  for (; sweeps < 10000; ++sweeps) {
    forChunks([&](size_t begin, size_t end) {
      double worst = 0.0;
      for (size_t i = begin; i < end; ++i) {
        double s = 0.0;
        for (uint64_t k = kOff[i]; k < kOff[i + 1]; ++k) s += kVal[k] * d[kCol[k]];
        Kd[i] = s;
        if (target[i] > 0.0) worst = std::max(worst, std::abs(d[i] * s / target[i] - 1.0));
      }
      chunkWorst[begin / kChunk] = worst;
    });
    if (*std::max_element(chunkWorst.begin(), chunkWorst.end()) <= tolerance) break;
    for (PatchId i = 0; i < n; ++i)
      if (target[i] > 0.0 && Kd[i] > 0.0) d[i] = std::sqrt(d[i] * target[i] / Kd[i]);
  }
  // F'_ij = d_i K_ij d_j / a_i; a patch with no exposed area sees nothing.
  for (size_t i = 0; i < n; ++i) {
    const double ai = area(PatchId(i));
    for (uint64_t k = kOff[i]; k < kOff[i + 1]; ++k)
      kVal[k] = ai > 0.0 ? d[i] * kVal[k] * d[kCol[k]] / ai : 0.0;
  }
  m->offsets = std::move(kOff);
  m->columns = std::move(kCol);
  m->values = std::move(kVal);
  m->reciprocityDefect = defect;
  m->balanceSweeps = std::max(1, sweeps);
  m->balanceSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace baker
