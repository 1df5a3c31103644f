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

#include "common/colour.h"
#include "common/enum_names.h"
#include "common/error.h"
#include "common/numeric.h"
#include "common/parallel.h"

namespace baker {
namespace {

double seconds(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}
double abs3(const glm::dvec3& v) { return std::abs(v.x) + std::abs(v.y) + std::abs(v.z); }

}  // namespace

// In SolverMethod's order.
constexpr const char* kSolverMethodNames[] = {"progressive", "gauss-seidel", "hierarchical"};

const char* toString(SolverMethod m) { return enumName(m, kSolverMethodNames); }

SolverMethod parseSolverMethod(const std::string& s) {
  return parseEnum<SolverMethod>(s, kSolverMethodNames, "solver");
}

// The hemicube rows and their transpose, 12 bytes an entry each, dense in the worst case.
double matrixBytesUpperBound(size_t n) {
  return 2.0 * (double(n) * double(n) * 12.0 + double(n) * 8.0);
}

double defaultMatrixMemoryLimit() {
  const double pages = double(sysconf(_SC_PHYS_PAGES)), size = double(sysconf(_SC_PAGE_SIZE));
  return pages > 0 && size > 0 ? 0.5 * pages * size : 4e9;
}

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

namespace {

// A solution's arrays sized for n patches: B and H zero, Hdirect and the method set.
Radiosity startSolution(SolverMethod method, size_t n) {
  Radiosity r;
  r.method = method;
  r.B.assign(n, glm::dvec3(0.0));
  r.H.assign(n, glm::dvec3(0.0));
  r.Hdirect.assign(n, glm::dvec3(0.0));
  r.Hemitters.assign(n, glm::dvec3(0.0));
  return r;
}

// Progressive refinement's state between shots: unshot light, cached rows, the running flux.
class Shooter {
 public:
  Shooter(const Patches& P, FormFactorEngine& engine, const std::vector<glm::dvec3>& directH,
          const SolverSettings& s)
      : P_(P),
        engine_(engine),
        directH_(directH),
        s_(s),
        n_(P.size()),
        r_(startSolution(SolverMethod::Progressive, P.size())) {}

  Radiosity run(const ProgressFn& progress);
  // Every row into *rows (the missing ones computed now) when converged and all were cached;
  // else rows stays empty and r.balance.reason says why. Call after run.
  void takeRows(Radiosity* r, FormFactorMatrix* rows);

 private:
  void start();
  void selectBatch();
  void computeMissingRows();
  // Shoots the batch in order (stopping early once the tolerance is met), then recounts.
  void shootBatch();
  void shoot(PatchId best);
  void finish();
  // The stopping measure: the unshot flux, or with absorbableTolerance the part that can land.
  double measure(bool absorbable) const {
    double m = 0.0;
    for (PatchId i = 0; i < n_; ++i)
      m += abs3(unshot_[i]) * P_.area[i] * (absorbable ? lands_[i] : 1.0);
    return m;
  }
  void record(uint64_t it) {
    r_.history.push_back({it, seconds(t0_), scale_ > 0 ? unshotFlux_ / scale_ : 0.0});
  }

  static constexpr size_t kBatch = 16;
  const Patches& P_;
  FormFactorEngine& engine_;
  const std::vector<glm::dvec3>& directH_;
  const SolverSettings& s_;
  const size_t n_;
  Radiosity r_;
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now();
  std::vector<glm::dvec3> unshot_, unshotEmission_;
  std::vector<glm::dvec3> unshotPatchEmission_;  // the other emitters' (Radiosity::Hemitters)
  double emitted_ = 0.0, totalArea_ = 0.0, unshotFlux_ = 0.0, landing_ = 0.0, cacheBytes_ = 0.0;
  // What the tolerance is a share of: the flux the shots start from plus the emitters' own flux
  // where their first bounce came in directH (SolverSettings::sampledEmitterFlux).
  double scale_ = 0.0;
  glm::dvec3 rhoArea_{0.0}, backFlux_{0.0};
  uint64_t maxIter_ = 0, it_ = 1;  // it_: the number of the next shot
  std::vector<FormFactorRow> cache_;
  std::vector<double> cachedBack_;
  // Share of a patch's shot that lands on some surface (front or back): its row sum plus its
  // back share once its row is known; 1 before (nothing known to escape).
  std::vector<double> lands_;
  std::vector<uint8_t> cached_;
  uint64_t rowsComputed_ = 0;
  std::vector<std::pair<double, PatchId>> batch_;
  std::vector<PatchId> missing_;
  std::vector<double> missingShare_;  // per missing row: its shooter's share of the flux
  std::vector<uint32_t> batchRays_;   // per missing row: rays cast for it (0: a hemicube's)
  std::vector<FormFactorRow> batchRows_;
  std::vector<double> batchBack_;
};

void Shooter::start() {
  unshot_.assign(n_, glm::dvec3(0.0));
  unshotEmission_.assign(n_, glm::dvec3(0.0));
  unshotPatchEmission_.assign(n_, glm::dvec3(0.0));
  for (PatchId i = 0; i < n_; ++i) {
    if (!directH_.empty()) r_.H[i] = r_.Hdirect[i] = directH_[i];
    r_.B[i] = P_.emission[i] + P_.reflectance[i] * r_.H[i];
    unshot_[i] = r_.B[i];
    if (s_.directEmitters.empty() || s_.directEmitters[i])
      unshotEmission_[i] = P_.emission[i];
    else
      unshotPatchEmission_[i] = P_.emission[i];
    emitted_ += P_.area[i] * sum3(unshot_[i]);
    totalArea_ += P_.area[i];
    rhoArea_ += P_.area[i] * P_.reflectance[i];
  }
  maxIter_ = s_.maxIterations ? s_.maxIterations : 100 * uint64_t(std::max<size_t>(n_, 1));
  cache_.resize(n_);
  cachedBack_.assign(n_, 0.0);
  lands_.assign(n_, 1.0);
  cached_.assign(n_, 0);
  unshotFlux_ = landing_ = emitted_;
  scale_ = emitted_ + s_.sampledEmitterFlux;
}

// The shooters: the kBatch patches with the most unshot flux (ties by id). Their missing rows are
// computed in parallel, then they shoot one after another in that order, each with the unshot
// light it holds at its turn. kBatch is fixed, never the thread count, so results do not depend
// on --threads.
void Shooter::selectBatch() {
  batch_.clear();
  for (PatchId i = 0; i < n_; ++i) {
    const double f = abs3(unshot_[i]) * P_.area[i];
    if (f <= 0.0) continue;
    if (batch_.size() < kBatch) {
      batch_.push_back({f, i});
      std::push_heap(batch_.begin(), batch_.end(), std::greater<>());
    } else if (f > batch_.front().first) {
      std::pop_heap(batch_.begin(), batch_.end(), std::greater<>());
      batch_.back() = {f, i};
      std::push_heap(batch_.begin(), batch_.end(), std::greater<>());
    }
  }
  std::sort(batch_.begin(), batch_.end(), [](const auto& x, const auto& y) {
    return x.first > y.first || (x.first == y.first && x.second < y.second);
  });
}

void Shooter::computeMissingRows() {
  missing_.clear();
  missingShare_.clear();
  for (const auto& [f, i] : batch_) {
    if (cached_[i]) continue;
    missing_.push_back(i);
    missingShare_.push_back(scale_ > 0.0 ? f / scale_ : 1.0);
  }
  batchRows_.resize(missing_.size());
  batchBack_.resize(missing_.size());
  batchRays_.resize(missing_.size());
  const auto tRows = std::chrono::steady_clock::now();
  parallelFor(missing_.size(), std::min<unsigned>(engine_.workers(), unsigned(missing_.size())),
              [&](size_t k, unsigned worker) {
                batchRays_[k] =
                    engine_.rowForShare(missing_[k], worker, missingShare_[k], &batchRows_[k]);
                batchBack_[k] = engine_.lastBackfaceFraction(worker);
              });
  for (const uint32_t rays : batchRays_) {
    r_.sampledRows += rays > 0 ? 1 : 0;
    r_.sampledRowRays += rays;
  }
  r_.rowSeconds += seconds(tRows);
  rowsComputed_ += missing_.size();
  for (size_t k = 0; k < missing_.size(); ++k) {
    const PatchId i = missing_[k];
    const double bytes = double(batchRows_[k].size()) * sizeof(batchRows_[k][0]);
    double sum = batchBack_[k];
    for (const auto& [j, f] : batchRows_[k]) sum += f;
    lands_[i] = std::min(1.0, sum);
    if (cacheBytes_ + bytes <= s_.rowCacheBytes) {
      cache_[i] = std::move(batchRows_[k]);
      cachedBack_[i] = batchBack_[k];
      cached_[i] = 1;
      cacheBytes_ += bytes;
    }
  }
}

void Shooter::shoot(PatchId best) {
  const FormFactorRow* row = nullptr;
  double back = 0.0;
  if (cached_[best]) {
    row = &cache_[best];
    back = cachedBack_[best];
  } else {
    const size_t k = size_t(std::find(missing_.begin(), missing_.end(), best) - missing_.begin());
    row = &batchRows_[k];
    back = batchBack_[k];
  }
  const glm::dvec3 shoot = s_.overshoot * unshot_[best] * P_.area[best];
  // The emission's share of this shot (all of it at the first shot when w = 1; with
  // overshooting the geometric series of later shots adds up to it).
  const glm::dvec3 shootEmission = s_.overshoot * unshotEmission_[best] * P_.area[best];
  unshotEmission_[best] *= 1.0 - s_.overshoot;
  const glm::dvec3 shootPatchEmission = s_.overshoot * unshotPatchEmission_[best] * P_.area[best];
  unshotPatchEmission_[best] *= 1.0 - s_.overshoot;
  backFlux_ += shoot * back;
  const double before = abs3(unshot_[best]) * P_.area[best];
  unshot_[best] *= 1.0 - s_.overshoot;
  const bool direct = shootEmission != glm::dvec3(0.0);
  const bool patchEmitter = shootPatchEmission != glm::dvec3(0.0);
  for (const auto& [j, f] : *row) {
    const glm::dvec3 dH = shoot * (f / P_.area[j]);
    r_.H[j] += dH;
    if (direct) r_.Hdirect[j] += shootEmission * (f / P_.area[j]);
    if (patchEmitter) r_.Hemitters[j] += shootPatchEmission * (f / P_.area[j]);
    const glm::dvec3 dB = P_.reflectance[j] * dH;
    r_.B[j] += dB;
    unshot_[j] += dB;
  }
  // Running |unshot| flux: exact for the shooter, an upper bound for receivers (their signs may
  // differ); the exact value is recomputed after every batch.
  unshotFlux_ += abs3(unshot_[best]) * P_.area[best] - before;
  for (const auto& [j, f] : *row) unshotFlux_ += abs3(P_.reflectance[j] * shoot * f);
}

void Shooter::shootBatch() {
  for (size_t bi = 0; bi < batch_.size() && it_ <= maxIter_; ++bi) {
    shoot(batch_[bi].second);
    r_.iterations = it_;
    if (it_ < 64 || it_ % 16 == 0) record(it_);
    ++it_;
    if (unshotFlux_ <= s_.tolerance * scale_) break;
  }
  // Recomputed each batch, not only updated incrementally, so rounding never drifts.
  unshotFlux_ = 0.0;
  for (PatchId i = 0; i < n_; ++i) unshotFlux_ += abs3(unshot_[i]) * P_.area[i];
  landing_ = measure(s_.absorbableTolerance);
}

void Shooter::finish() {
  r_.finalValue = scale_ > 0 ? unshotFlux_ / scale_ : 0.0;
  r_.absorbableUnshot = scale_ > 0 ? measure(true) / scale_ : 0.0;
  if (r_.history.empty() || r_.history.back().iteration != r_.iterations) record(r_.iterations);
  // Energy before the ambient term: the ambient estimate is light not yet delivered.
  r_.energy = frontBalance(P_, directH_, r_.H);
  r_.energy.absorbedBackFaces = backFlux_;
  r_.energy.absorbed += backFlux_;
  for (PatchId i = 0; i < n_; ++i) r_.energy.unshot += unshot_[i] * P_.area[i];
  r_.energy.escaped = r_.energy.emitted - r_.energy.absorbed - r_.energy.unshot;
  // The ambient term is for displaying intermediate solutions (Cohen et al. 1988, sec. 4): a
  // converged solution is left as it is, or patches no light can reach would be lit by it.
  if (s_.ambient && !r_.converged && totalArea_ > 0.0) {
    glm::dvec3 unshotAvg(0.0);
    for (PatchId i = 0; i < n_; ++i) unshotAvg += unshot_[i] * P_.area[i];
    unshotAvg /= totalArea_;
    const glm::dvec3 rhoAvg = rhoArea_ / totalArea_;
    r_.ambient = unshotAvg / (glm::dvec3(1.0) - rhoAvg);
    for (PatchId i = 0; i < n_; ++i) {
      r_.H[i] += r_.ambient;
      r_.B[i] += P_.reflectance[i] * r_.ambient;
    }
  }
  r_.seconds = seconds(t0_);
}

Radiosity Shooter::run(const ProgressFn& progress) {
  start();
  record(0);
  if (scale_ > 0.0) {
    while (it_ <= maxIter_ && landing_ > s_.tolerance * scale_) {
      selectBatch();
      if (batch_.empty()) break;
      computeMissingRows();
      shootBatch();
      const double done =
          std::log(std::max(landing_ / scale_, eps::kTinyPositive)) / std::log(s_.tolerance);
      if (progress && !progress(size_t(std::min(1.0, done) * 1000), 1000)) throw Cancelled();
    }
    r_.converged = landing_ <= s_.tolerance * scale_;  // exact: every batch ends with a recount
  } else {
    r_.converged = true;
  }
  finish();
  return std::move(r_);
}

void Shooter::takeRows(Radiosity* r, FormFactorMatrix* rows) {
  RowBalance& b = r->balance;
  b.rowsShot = rowsComputed_;
  if (!r->converged) {
    b.reason = "stopped before converging";
    return;
  }
  if (rowsComputed_ > uint64_t(std::count(cached_.begin(), cached_.end(), 1))) {
    b.reason =
        fmt::format("the row cache ({:.2g} GB) held only part of the rows", s_.rowCacheBytes / 1e9);
    return;
  }
  const auto t0 = std::chrono::steady_clock::now();
  missing_.clear();
  for (PatchId i = 0; i < n_; ++i)
    if (!cached_[i]) missing_.push_back(i);
  b.rowsAdded = missing_.size();
  parallelFor(missing_.size(), engine_.workers(), [&](size_t k, unsigned worker) {
    engine_.row(missing_[k], worker, &cache_[missing_[k]]);
    cachedBack_[missing_[k]] = engine_.lastBackfaceFraction(worker);
  });
  r->rowSeconds += seconds(t0);
  *rows = matrixFromRows(&cache_, std::move(cachedBack_));
  b.seconds = seconds(t0);
}

}  // namespace

Radiosity solveProgressive(const Patches& P, FormFactorEngine& engine,
                           const std::vector<glm::dvec3>& directH, const SolverSettings& s,
                           const ProgressFn& progress, FormFactorMatrix* rows) {
  Shooter shooter(P, engine, directH, s);
  Radiosity r = shooter.run(progress);
  if (rows) shooter.takeRows(&r, rows);
  return r;
}

Radiosity balanceShotRows(const Patches& P, FormFactorMatrix rows,
                          const std::vector<glm::dvec3>& directH, const SolverSettings& s,
                          const std::vector<double>& share, unsigned threads, Radiosity shot) {
  if (rows.offsets.size() <= 1) return shot;  // solveProgressive gave no rows
  const auto t0 = std::chrono::steady_clock::now();
  balanceReciprocity(P, &rows, eps::kBalanceTolerance, share, threads);
  Radiosity r = solveGaussSeidel(P, rows, directH, s, {}, &shot.B);
  double change = 0.0, reflected = 0.0;
  for (PatchId i = 0; i < P.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      change = std::max(change, std::abs(r.B[i][c] - shot.B[i][c]));
      reflected = std::max(reflected, P.reflectance[i][c] * r.H[i][c]);
    }
  RowBalance& b = shot.balance;
  b.balanced = true;
  b.balanceSweeps = rows.balanceSweeps;
  b.sweeps = r.iterations;
  b.change = reflected > 0.0 ? change / reflected : 0.0;
  b.seconds += seconds(t0);
  shot.B = std::move(r.B);
  shot.H = std::move(r.H);
  shot.Hdirect = std::move(r.Hdirect);
  shot.Hemitters = std::move(r.Hemitters);
  shot.energy = r.energy;
  shot.converged = r.converged;
  shot.ambient = glm::dvec3(0.0);
  shot.seconds += b.seconds;
  return shot;
}

Radiosity solveGaussSeidel(const Patches& P, const FormFactorMatrix& F,
                           const std::vector<glm::dvec3>& directH, const SolverSettings& s,
                           const ProgressFn& progress, const std::vector<glm::dvec3>* start) {
  const auto t0 = std::chrono::steady_clock::now();
  const size_t n = P.size();
  Radiosity r = startSolution(SolverMethod::GaussSeidel, n);
  std::vector<glm::dvec3> H0(n, glm::dvec3(0.0));
  if (!directH.empty()) H0 = directH;
  for (PatchId i = 0; i < n; ++i) r.B[i] = P.emission[i] + P.reflectance[i] * H0[i];
  if (start) r.B = *start;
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
      if (s.directEmitters.empty() || s.directEmitters[j])
        r.Hdirect[i] += gVal[k] * P.emission[j];
      else
        r.Hemitters[i] += gVal[k] * P.emission[j];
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
      // Relative to the largest reflected part, not to B: an emitter's B (the Cornell box's lamp
      // is 100 times its walls) would let the walls stop 10% short at a tolerance of 1e-3.
      const glm::dvec3 reflected = P.reflectance[i] * H;
      maxB = std::max({maxB, reflected.x, reflected.y, reflected.z});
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
    if (progress &&
        !progress(size_t(std::min(1.0, std::log(std::max(r.finalValue, eps::kTinyPositive)) /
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
