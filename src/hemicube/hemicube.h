// Form factors between patches. F_ij is the fraction of the energy leaving patch i (a uniform
// diffuse emitter) that arrives directly at patch j. Three methods:
//  - Hemicube (Cohen & Greenberg 1985): a software rasteriser draws every patch into the five
//    faces of a hemicube on patch i; each pixel adds its delta form factor to the patch it sees.
//  - OSMesa: the same hemicube drawn by Mesa's llvmpipe with patch ids as 24-bit colours.
//  - Raycast: Lambert's contour integral from points on i to each patch j, with Embree rays for
//    visibility. Slow; the independent check for occluded scenes.
// Needs: Patches (geometry, surfaces). Gives: sparse rows of F, one patch at a time (for
// shooting) or all at once (for the Gauss-Seidel reference and `baker formfactors`).
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "bspray/occluder.h"
#include "common/numeric.h"
#include "common/parallel.h"
#include "patch/patch.h"

namespace baker {

enum class FormFactorMethod : uint8_t { Hemicube, OSMesa, Raycast };
const char* toString(FormFactorMethod m);
FormFactorMethod parseFormFactorMethod(const std::string& s);  // throws UsageError

// Delta form factors of a hemicube of `resolution` pixels along a full face (even, >= 2).
// top[y * res + x]: 1 / (pi (x^2 + y^2 + 1)^2) dA at pixel centres, x, y in [-1, 1].
// side[z * res + x], z from the base (row 0) up, res/2 rows: z / (pi (x^2 + z^2 + 1)^2) dA.
// Normalised so that top + 4 sides sums to 1 in double precision; rawSum is the sum before.
struct DeltaFormFactors {
  int resolution = 0;
  std::vector<double> top, side;
  double rawSum = 0.0;
};
DeltaFormFactors makeDeltaFormFactors(int resolution);

struct FormFactorSettings {
  FormFactorMethod method = FormFactorMethod::Hemicube;
  int resolution = 128;  // hemicube pixels along a full face
  // A random rotation about the normal per hemicube: a regular grid of patches otherwise samples
  // a small source's edges coherently, and its rows all see it too small or too large alike
  // (Cornell's floor saw the lamp 3% small at resolution 128; docs/measurements.md, issue 12).
  bool rotate = true;
  int samples = 1;  // hemicubes per patch on a sqrt(samples)^2 sub-grid (against the
                    // proximity error of one centre sample); for raycast: points on
                    // the receiver and on each source, each
  uint64_t seed = 1;
  // Where each patch's hemicubes stand when not on its plain sub-grid (exposedEyes); null: the
  // plain grid everywhere. Not owned.
  const struct HemicubeEyes* eyes = nullptr;
  // Software hemicube: skip what is hidden behind what is already drawn (conservative: the same
  // pixels either way; off only to check exactly that, tests/hemicube_test.cpp).
  bool occlusionCull = true;
  // Progressive refinement, software hemicube: a shooter whose unshot flux (when its row is
  // first needed) is below this share of the emitted flux gets its row from rays instead
  // (RayShotRows, in number proportional to its flux): a row's error moves only the light of
  // its shot, and most shooters of a large level carry very little (pandora: 93% of the rows,
  // 31% of the first shots' flux below 1e-4). 0: every row from a hemicube.
  double sampledRowShare = 1e-4;
  // The rays of a sampled row at that share; below it in proportion to the shooter's flux (at
  // least RayShotRows::kMinRays), so each ray carries the same light: for a given number of
  // rays the allocation of least variance.
  uint32_t sampledRowRays = 4096;
};

// Per patch, the points (weights summing to 1) its hemicubes stand at, or an empty list for the
// plain sub-grid.
struct HemicubeEyes {
  std::vector<std::vector<SubSample>> points;
  // Per patch, the share of its area that is exposed (1 outside contact; empty: all 1).
  std::vector<double> share;
};

using FormFactorRow = std::vector<std::pair<PatchId, double>>;  // (j, F_ij), j ascending

// Computes rows of F. row() may be called concurrently with distinct worker indices below
// workers(); results never depend on which worker computes a row.
class FormFactorEngine {
 public:
  virtual ~FormFactorEngine() = default;
  virtual void row(PatchId i, unsigned worker, FormFactorRow* out) = 0;
  // Row i for a shooter with `share` of the emitted flux: an engine may make it more cheaply
  // when the share is small (FormFactorSettings::sampledRowShare). Returns the rays it cast
  // instead of a hemicube, 0 when it computed the full row.
  virtual uint32_t rowForShare(PatchId i, unsigned worker, double share, FormFactorRow* out) {
    (void)share;
    row(i, worker, out);
    return 0;
  }
  virtual unsigned workers() const = 0;
  // Fraction of row i's hemicube that saw the back of a single-sided surface (absorbed there).
  virtual double lastBackfaceFraction(unsigned worker) const {
    (void)worker;
    return 0.0;
  }
  // Bounding spheres and polygons the last row skipped as hidden (software hemicube only).
  virtual uint64_t lastOcclusionCulls(unsigned worker) const {
    (void)worker;
    return 0;
  }
};

// `sceneSize` is the level's L (numeric.h): it scales the near-plane and ray offsets.
// `threads`: the workers rows may be computed on at once (0 = all cores; RunContext::threads).
std::unique_ptr<FormFactorEngine> makeFormFactorEngine(const Patches& patches,
                                                       const FormFactorSettings& settings,
                                                       double sceneSize, unsigned threads = 0);

// All rows, in CSR form, with each row's share that landed on back faces.
struct FormFactorMatrix {
  std::vector<uint64_t> offsets{0};
  std::vector<PatchId> columns;
  std::vector<double> values;
  std::vector<double> back;  // per row: fraction absorbed by the backs of single-sided surfaces
  double seconds = 0.0;
  double balanceSeconds = 0.0;
  int balanceSweeps = 0;           // 0: not balanced
  double reciprocityDefect = 0.0;  // max_j |sum_i A_i F_ij / (A_j sum_k F_jk) - 1| before balancing
  size_t bytes() const {
    return offsets.size() * 8 + columns.size() * 4 + values.size() * 8 + back.size() * 8;
  }
};
// Per-patch rows (and their back shares) as a matrix in CSR form; each row is freed once copied.
FormFactorMatrix matrixFromRows(std::vector<FormFactorRow>* rows, std::vector<double> back);
FormFactorMatrix computeFormFactorMatrix(const Patches& patches, const FormFactorSettings& settings,
                                         double sceneSize, unsigned threads = 0,
                                         const ProgressFn& progress = {});

// Eyes on the exposed part of patches partly inside a solid (Occluder::enclosed at 4 x 4
// sub-points, as the lightmaps' exposed share): a patch half under a block holds its reflected
// light on its visible half (B averages over the whole patch, the hidden half at zero), so that
// light must leave from there. From the plain centre it left into the block's inside (all lost
// on back faces) whenever the centre was covered; from a plain sub-grid, the covered share of it.
// The exposed points of a k x k sub-grid (k at least 2), weights renormalised; where none of
// them is exposed, the exposed sub-point nearest the exposed part's centroid. Patches wholly
// exposed or wholly enclosed keep the plain grid (an empty list), so levels without contact are
// unchanged.
HemicubeEyes exposedEyes(const Patches& patches, const Occluder& occluder, int samples,
                         unsigned threads);

// Makes the matrix exactly reciprocal (a_i F_ij = a_j F_ji) while keeping every row's sum (its
// measured share of energy reaching front faces), by symmetric Sinkhorn-Knopp scaling of the
// exchange matrix X_ij = a_i F_ij, a_i the exposed area A_i share_i (`share` from exposedEyes;
// empty: a = A). Exposed, not whole: a patch half under a block sees and is seen with its visible
// half, so it is that half's area for which a_i F_ij = a_j F_ji holds (Knight 2008, "The
// Sinkhorn-Knopp algorithm: convergence and applications"): S = D K D with K the symmetric
// inverse-variance mean of X and X^T (K_ij = (a_j X_ij + a_i X_ji) / (a_i + a_j)) and D
// diagonal, iterated until every row sum is within `tolerance` of its target. A hemicube guarantees
// row sums but only approximates reciprocity; with both, gathering and shooting solve one system,
// energy is conserved and a furnace is exact. Rows with nothing in them are left alone.
void balanceReciprocity(const Patches& patches, FormFactorMatrix* m,
                        double tolerance = eps::kBalanceTolerance,
                        const std::vector<double>& share = {}, unsigned threads = 0);

// The ray-cast form factor from patch i to patch j, averaged over i: at each of i's sample points
// xi[0..ni) (weights summing to 1), Lambert's contour integral over j's pieces times the weight of
// j's sample points xj[0..nj) it sees unblocked; nothing where the point sees j's back. The
// ray-cast engine's entry, and the hierarchical solver's link between two patches near each other.
double rayCastPairFormFactor(const Patches& patches, PatchId i, PatchId j, const SubSample* xi,
                             size_t ni, const SubSample* xj, size_t nj, const Occluder& occluder);

// Rows read from a matrix: lets progressive refinement run on exactly Gauss-Seidel's F.
class MatrixRowEngine final : public FormFactorEngine {
 public:
  explicit MatrixRowEngine(const FormFactorMatrix& m) : m_(m) {}
  void row(PatchId i, unsigned worker, FormFactorRow* out) override;
  unsigned workers() const override { return 1; }
  double lastBackfaceFraction(unsigned) const override { return last_; }

 private:
  const FormFactorMatrix& m_;
  double last_ = 0.0;
};

}  // namespace baker
