// Both solvers and the energy bookkeeping.
//
// Progressive refinement (Cohen, Chen, Wallace & Greenberg 1988, sec. 3): each patch holds B and
// an unshot dB (initially E + rho H0). The shooter i maximises sum over channels of dB_i A_i; each
// receiver j gets dH_j = dB_i F_ij A_i / A_j (reciprocity, A_i F_ij = A_j F_ji), adding rho_j dH_j
// to B_j and dB_j. With overshooting (successive over-relaxation of the Southwell iteration
// that shooting is, cf. Gortler, Cohen & Slusallek 1994) the shooter sends w dB_i and keeps
// (1 - w) dB_i, which may be negative; shooters are then chosen by |dB| A. The ambient term (sec.
// 4) estimates the light not yet shot, spread evenly: ambient = R * sum(dB A) / sum(A) with R = 1 /
// (1 - rho_avg), and adds rho_j ambient to B_j.
//
// Gauss-Seidel: B_i <- E_i + rho_i (H0_i + sum_j F_ij B_j), in place, in patch order; the
// residual is the largest change of B in a sweep over the largest B. The gathering coefficients
// come from the hemicube rows by reciprocity, F_ij = F_ji A_j / A_i (the hemicube on j measures
// F_ji). That is the system progressive refinement solves, so the two agree to the tolerance,
// and since every hemicube row sums to at most 1, sum_i A_i F_ij <= A_j: energy is conserved to
// rounding. (Gathering with patch i's own hemicube instead would solve a different system, off
// by the hemicube's reciprocity error, about 1-2% at default settings, and would not conserve
// energy.) The iteration converges for rho < 1: the scaled matrix rho A F / A is a contraction
// in the area-weighted 1-norm.
#include "solver/solver.h"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "common/error.h"
#include "common/parallel.h"

namespace baker {
namespace {

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
double sum3(const glm::dvec3& v) { return v.x + v.y + v.z; }
double abs3(const glm::dvec3& v) { return std::abs(v.x) + std::abs(v.y) + std::abs(v.z); }

}  // namespace

const char* toString(SolverMethod m) {
  return m == SolverMethod::Progressive ? "progressive" : "gauss-seidel";
}

SolverMethod parseSolverMethod(const std::string& s) {
  if (s == "progressive") return SolverMethod::Progressive;
  if (s == "gauss-seidel") return SolverMethod::GaussSeidel;
  throw UsageError("unknown solver '" + s + "' (use progressive or gauss-seidel)");
}

// The hemicube rows and their transpose, 12 bytes an entry each, dense in the worst case.
double matrixBytesUpperBound(size_t n) {
  return 2.0 * (double(n) * double(n) * 12.0 + double(n) * 8.0);
}

double defaultMatrixMemoryLimit() {
  const double pages = double(sysconf(_SC_PHYS_PAGES)), size = double(sysconf(_SC_PAGE_SIZE));
  return pages > 0 && size > 0 ? 0.5 * pages * size : 4e9;
}

namespace {

// Emission and front-face absorption from the solution; back-face and unshot terms are added
// by each solver, escaped is what remains.
Energy frontBalance(const Patches& P, const std::vector<glm::dvec3>& directH,
                    const std::vector<glm::dvec3>& H) {
  Energy e;
  for (PatchId i = 0; i < P.size(); ++i) {
    e.emitted += P.area[i] * (P.emission[i] + (directH.empty() ? glm::dvec3(0.0) : directH[i]));
    e.absorbed += P.area[i] * (glm::dvec3(1.0) - P.reflectance[i]) * H[i];
  }
  return e;
}

}  // namespace

Radiosity solveProgressive(const Patches& P, FormFactorEngine& engine,
                           const std::vector<glm::dvec3>& directH, const SolverSettings& s,
                           const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = P.size();
  Radiosity r;
  r.method = SolverMethod::Progressive;
  r.B.resize(n);
  r.H.assign(n, glm::dvec3(0.0));
  std::vector<glm::dvec3> unshot(n), unshotEmission(n, glm::dvec3(0.0));
  r.Hdirect.assign(n, glm::dvec3(0.0));
  double emitted = 0.0, totalArea = 0.0;
  glm::dvec3 rhoArea(0.0);
  for (PatchId i = 0; i < n; ++i) {
    if (!directH.empty()) r.H[i] = r.Hdirect[i] = directH[i];
    r.B[i] = P.emission[i] + P.reflectance[i] * r.H[i];
    unshot[i] = r.B[i];
    if (s.directEmitters.empty() || s.directEmitters[i]) unshotEmission[i] = P.emission[i];
    emitted += P.area[i] * sum3(unshot[i]);
    totalArea += P.area[i];
    rhoArea += P.area[i] * P.reflectance[i];
  }
  const uint64_t maxIter =
      s.maxIterations ? s.maxIterations : 100 * uint64_t(std::max<size_t>(n, 1));
  std::vector<FormFactorRow> cache(n);
  std::vector<double> cachedBack(n, 0.0);
  // Share of a patch's shot that lands on some surface (front or back): its row sum plus its
  // back share once its row is known; 1 before (nothing known to escape).
  std::vector<double> lands(n, 1.0);
  std::vector<uint8_t> cached(n, 0);
  glm::dvec3 backFlux(0.0);
  double cacheBytes = 0.0;
  constexpr size_t kBatch = 16;
  std::vector<std::pair<double, PatchId>> batch;
  std::vector<PatchId> missing;
  std::vector<FormFactorRow> batchRows;
  std::vector<double> batchBack;
  double unshotFlux = emitted;
  // The stopping measure: the unshot flux, or with absorbableTolerance the part that can land.
  auto measure = [&](bool absorbable) {
    double m = 0.0;
    for (PatchId i = 0; i < n; ++i)
      m += abs3(unshot[i]) * P.area[i] * (absorbable ? lands[i] : 1.0);
    return m;
  };
  double landing = emitted;
  auto record = [&](uint64_t it) {
    r.history.push_back({it, seconds(t0), emitted > 0 ? unshotFlux / emitted : 0.0});
  };
  record(0);
  if (emitted > 0.0) {
    uint64_t it = 1;  // the number of the next shot
    while (it <= maxIter && landing > s.tolerance * emitted) {
      // The shooters: the kBatch patches with the most unshot flux (ties by id). Their missing
      // rows are computed in parallel, then they shoot one after another in that order, each
      // with the unshot light it holds at its turn. kBatch is fixed, never the thread count, so
      // results do not depend on --threads.
      batch.clear();
      for (PatchId i = 0; i < n; ++i) {
        const double f = abs3(unshot[i]) * P.area[i];
        if (f <= 0.0) continue;
        if (batch.size() < kBatch) {
          batch.push_back({f, i});
          std::push_heap(batch.begin(), batch.end(), std::greater<>());
        } else if (f > batch.front().first) {
          std::pop_heap(batch.begin(), batch.end(), std::greater<>());
          batch.back() = {f, i};
          std::push_heap(batch.begin(), batch.end(), std::greater<>());
        }
      }
      if (batch.empty()) break;
      std::sort(batch.begin(), batch.end(), [](const auto& x, const auto& y) {
        return x.first > y.first || (x.first == y.first && x.second < y.second);
      });
      missing.clear();
      for (const auto& [f, i] : batch)
        if (!cached[i]) missing.push_back(i);
      batchRows.resize(missing.size());
      batchBack.resize(missing.size());
      const auto tRows = std::chrono::steady_clock::now();
      parallelFor(missing.size(), std::min<unsigned>(engine.workers(), unsigned(missing.size())),
                  [&](size_t k, unsigned worker) {
                    engine.row(missing[k], worker, &batchRows[k]);
                    batchBack[k] = engine.lastBackfaceFraction(worker);
                  });
      r.rowSeconds += seconds(tRows);
      for (size_t k = 0; k < missing.size(); ++k) {
        const PatchId i = missing[k];
        const double bytes = double(batchRows[k].size()) * sizeof(batchRows[k][0]);
        double sum = batchBack[k];
        for (const auto& [j, f] : batchRows[k]) sum += f;
        lands[i] = std::min(1.0, sum);
        if (cacheBytes + bytes <= s.rowCacheBytes) {
          cache[i] = std::move(batchRows[k]);
          cachedBack[i] = batchBack[k];
          cached[i] = 1;
          cacheBytes += bytes;
        }
      }
      for (size_t bi = 0; bi < batch.size() && it <= maxIter; ++bi) {
        const PatchId best = batch[bi].second;
        const FormFactorRow* row = nullptr;
        double back = 0.0;
        if (cached[best]) {
          row = &cache[best];
          back = cachedBack[best];
        } else {
          const size_t k =
              size_t(std::find(missing.begin(), missing.end(), best) - missing.begin());
          row = &batchRows[k];
          back = batchBack[k];
        }
        const glm::dvec3 shoot = s.overshoot * unshot[best] * P.area[best];
        // The emission's share of this shot (all of it at the first shot when w = 1; with
        // overshooting the geometric series of later shots adds up to it).
        const glm::dvec3 shootEmission = s.overshoot * unshotEmission[best] * P.area[best];
        unshotEmission[best] *= 1.0 - s.overshoot;
        backFlux += shoot * back;
        const double before = abs3(unshot[best]) * P.area[best];
        unshot[best] *= 1.0 - s.overshoot;
        const bool direct = shootEmission != glm::dvec3(0.0);
        for (const auto& [j, f] : *row) {
          const glm::dvec3 dH = shoot * (f / P.area[j]);
          r.H[j] += dH;
          if (direct) r.Hdirect[j] += shootEmission * (f / P.area[j]);
          const glm::dvec3 dB = P.reflectance[j] * dH;
          r.B[j] += dB;
          unshot[j] += dB;
        }
        // Running |unshot| flux: exact for the shooter, an upper bound for receivers (their signs
        // may differ); the exact value is recomputed after every batch.
        unshotFlux += abs3(unshot[best]) * P.area[best] - before;
        for (const auto& [j, f] : *row) unshotFlux += abs3(P.reflectance[j] * shoot * f);
        r.iterations = it;
        if (it < 64 || it % 16 == 0) record(it);
        ++it;
        if (unshotFlux <= s.tolerance * emitted) break;
      }
      // Recomputed each batch, not only updated incrementally, so rounding never drifts.
      unshotFlux = 0.0;
      for (PatchId i = 0; i < n; ++i) unshotFlux += abs3(unshot[i]) * P.area[i];
      landing = measure(s.absorbableTolerance);
      if (progress && !progress(size_t(std::min(1.0, std::log(std::max(landing / emitted, 1e-300)) /
                                                         std::log(s.tolerance)) *
                                       1000),
                                1000))
        throw Cancelled();
    }
    r.converged = landing <= s.tolerance * emitted;  // exact: every batch ends with a recount
  } else {
    r.converged = true;
  }
  r.finalValue = emitted > 0 ? unshotFlux / emitted : 0.0;
  r.absorbableUnshot = emitted > 0 ? measure(true) / emitted : 0.0;
  if (r.history.empty() || r.history.back().iteration != r.iterations) record(r.iterations);
  // Energy before the ambient term: the ambient estimate is light not yet delivered.
  r.energy = frontBalance(P, directH, r.H);
  r.energy.absorbedBackFaces = backFlux;
  r.energy.absorbed += backFlux;
  for (PatchId i = 0; i < n; ++i) r.energy.unshot += unshot[i] * P.area[i];
  r.energy.escaped = r.energy.emitted - r.energy.absorbed - r.energy.unshot;
  // The ambient term is for displaying intermediate solutions (Cohen et al. 1988, sec. 4): a
  // converged solution is left as it is, or patches no light can reach would be lit by it.
  if (s.ambient && !r.converged && totalArea > 0.0) {
    glm::dvec3 unshotAvg(0.0);
    for (PatchId i = 0; i < n; ++i) unshotAvg += unshot[i] * P.area[i];
    unshotAvg /= totalArea;
    const glm::dvec3 rhoAvg = rhoArea / totalArea;
    r.ambient = unshotAvg / (glm::dvec3(1.0) - rhoAvg);
    for (PatchId i = 0; i < n; ++i) {
      r.H[i] += r.ambient;
      r.B[i] += P.reflectance[i] * r.ambient;
    }
  }
  r.seconds = seconds(t0);
  return r;
}

Radiosity solveGaussSeidel(const Patches& P, const FormFactorMatrix& F,
                           const std::vector<glm::dvec3>& directH, const SolverSettings& s,
                           const ProgressFn& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = P.size();
  Radiosity r;
  r.method = SolverMethod::GaussSeidel;
  r.B.resize(n);
  r.H.assign(n, glm::dvec3(0.0));
  std::vector<glm::dvec3> H0(n, glm::dvec3(0.0));
  if (!directH.empty()) H0 = directH;
  for (PatchId i = 0; i < n; ++i) r.B[i] = P.emission[i] + P.reflectance[i] * H0[i];
  r.Hdirect = H0;
  // Gather rows G_i = {(j, F_ji A_j / A_i)}: the transpose of the hemicube rows, scaled.
  std::vector<uint64_t> gOff(n + 1, 0);
  for (uint64_t k = 0; k < F.columns.size(); ++k) ++gOff[F.columns[k] + 1];
  for (size_t i = 0; i < n; ++i) gOff[i + 1] += gOff[i];
  std::vector<PatchId> gCol(F.columns.size());
  std::vector<double> gVal(F.columns.size());
  {
    std::vector<uint64_t> fill(gOff.begin(), gOff.end() - 1);
    for (PatchId j = 0; j < n; ++j)
      for (uint64_t k = F.offsets[j]; k < F.offsets[j + 1]; ++k) {
        const PatchId i = F.columns[k];
        gCol[fill[i]] = j;
        gVal[fill[i]++] = F.values[k] * P.area[j] / P.area[i];
      }
  }
  for (PatchId i = 0; i < n; ++i)
    for (uint64_t k = gOff[i]; k < gOff[i + 1]; ++k) {
      const PatchId j = gCol[k];
      if (s.directEmitters.empty() || s.directEmitters[j]) r.Hdirect[i] += gVal[k] * P.emission[j];
    }
  const uint64_t maxIter = s.maxIterations ? s.maxIterations : 100000;
  for (uint64_t it = 1; it <= maxIter; ++it) {
    double maxChange = 0.0, maxB = 0.0;
    for (PatchId i = 0; i < n; ++i) {
      glm::dvec3 gathered(0.0);
      for (uint64_t k = gOff[i]; k < gOff[i + 1]; ++k) gathered += gVal[k] * r.B[gCol[k]];
      const glm::dvec3 H = H0[i] + gathered;
      const glm::dvec3 B = P.emission[i] + P.reflectance[i] * H;
      const glm::dvec3 d = glm::abs(B - r.B[i]);
      maxChange = std::max({maxChange, d.x, d.y, d.z});
      maxB = std::max({maxB, B.x, B.y, B.z});
      r.B[i] = B;
      r.H[i] = H;
    }
    r.iterations = it;
    r.finalValue = maxB > 0 ? maxChange / maxB : 0.0;
    r.history.push_back({it, seconds(t0), r.finalValue});
    if (r.finalValue <= s.tolerance) {
      r.converged = true;
      break;
    }
    if (progress && !progress(size_t(std::min(1.0, std::log(std::max(r.finalValue, 1e-300)) /
                                                       std::log(s.tolerance)) *
                                     1000),
                              1000))
      throw Cancelled();
  }
  // Flux leaving patch i is A_i B_i; the row's back share of it hits black backs.
  r.energy = frontBalance(P, directH, r.H);
  if (!F.back.empty())
    for (PatchId i = 0; i < n; ++i) r.energy.absorbedBackFaces += P.area[i] * r.B[i] * F.back[i];
  r.energy.absorbed += r.energy.absorbedBackFaces;
  r.energy.escaped = r.energy.emitted - r.energy.absorbed;
  r.seconds = seconds(t0);
  return r;
}

}  // namespace baker
