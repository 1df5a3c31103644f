// The software hemicube (Cohen & Greenberg 1985). For each hemicube the patches are visited
// through a bounding-volume hierarchy (patch_bvh.h), the child on the eye's side first. A node
// above kGroup patches is culled by its bounding sphere against the half-space above the base,
// against each face's frustum, and against what is already drawn there (occlusion culling with
// a coarse depth buffer: per 8 x 8 tile the farthest depth drawn; Greene, Kass & Miller 1993,
// "Hierarchical Z-buffer visibility", one level); a smaller subtree is drawn as one run of
// patches, each culled by its sphere against the base and the frusta, and each clipped polygon
// against the depth tiles under its screen rectangle before it is rasterised. The occlusion
// cull is conservative: something is skipped on a face only when every pixel it could touch
// already holds something nearer than its nearest point, so no pixel it could have written
// changes (tests/hemicube_test.cpp OcclusionCullingChangesNoPixel). Surviving pieces are
// transformed once into the hemicube frame, swizzled into each face's (u, v, w) frame, clipped
// against the face's frustum planes, the base plane and a near plane (Sutherland & Hodgman
// 1974), projected, and rasterised into an id + depth buffer.
//
// Fill rule: a pixel centre on an edge (within kEdgeTie pixels) belongs to the polygon for which
// that edge runs "down or left" (a top-left rule), so shared edges neither overlap nor crack,
// even where the two copies of an edge differ by rounding, and a closed room's row sums to 1
// up to rounding (tests/hemicube_test.cpp ClosedRoomRowsSumToOne found both kinds of crack).
//
// Depth: 1/w is affine in screen space for a planar polygon; it is evaluated from the patch's
// plane, not interpolated, so it is exact at every pixel.
// Back faces of single-sided surfaces occlude and receive nothing (what they see is absorbed).
#include <algorithm>
#include <cmath>
#include <limits>
#include <mutex>
#include <numbers>

#include "common/numeric.h"
#include "hemicube/engine_common.h"
#include "hemicube/patch_bvh.h"

namespace baker {
namespace {

constexpr PatchId kBackFace = kInvalidPatch - 1;

// floor(v) and ceil(v) as ints, exactly, for v in int's range (where int(std::floor(v)) is
// defined): truncation, corrected by one where it went the wrong way. The x86-64 baseline has no
// rounding instruction (SSE4.1's roundsd), and GCC's inline std::floor takes more steps: the
// Cornell box's bake without lightmaps used 4% less CPU (perf stat task-clock, 8 interleaved runs).
inline int floorToInt(double v) {
  const int i = int(v);
  return i - (double(i) > v ? 1 : 0);
}
inline int ceilToInt(double v) {
  const int i = int(v);
  return i + (double(i) < v ? 1 : 0);
}

struct Plane {  // a u + b v + c w + d >= 0
  double a, b, c, d;
};

// Face f's (u, v, w) from hemicube coordinates (X, Y, Z): see the table in the header comment of
// engine_common.h. All five frames are right-handed.
inline glm::dvec3 toFace(int f, const glm::dvec3& q) {
  switch (f) {
    case 0:
      return {q.x, q.y, q.z};
    case 1:
      return {q.y, q.z, q.x};
    case 2:
      return {-q.y, q.z, -q.x};
    case 3:
      return {-q.x, q.z, q.y};
    default:
      return {q.x, q.z, -q.y};
  }
}

// What a hemicube reads of each patch, copied into the hierarchy's leaf order: a walk over the
// hierarchy then reads memory in sequence (in patch order it missed the cache on every patch:
// bench/hemicube_bench, 20k patches, 4.1 ms a hemicube against 2.7 ms).
struct PatchSlots {
  std::vector<glm::dvec3> centre, normal;
  std::vector<double> radius;
  std::vector<SurfaceId> surface;
  std::vector<uint32_t> pieceOffsets, vertexOffsets;  // as Patches', per slot
  std::vector<glm::dvec3> vertices;

  PatchSlots(const Patches& P, const PatchGeometry& geo, const std::vector<PatchId>& order) {
    pieceOffsets.push_back(0);
    vertexOffsets.push_back(0);
    for (const PatchId j : order) {
      centre.push_back(geo.center[j]);
      normal.push_back(P.normal[j]);
      radius.push_back(geo.radius[j]);
      surface.push_back(P.surface[j]);
      for (uint32_t q = P.pieceOffsets[j]; q < P.pieceOffsets[j + 1]; ++q) {
        for (uint32_t v = P.vertexOffsets[q]; v < P.vertexOffsets[q + 1]; ++v)
          vertices.push_back(P.vertices[v]);
        vertexOffsets.push_back(uint32_t(vertices.size()));
      }
      pieceOffsets.push_back(uint32_t(vertexOffsets.size() - 1));
    }
  }
};

class SoftwareHemicube final : public FormFactorEngine {
 public:
  SoftwareHemicube(const Patches& patches, const FormFactorSettings& s, double L, unsigned threads)
      : geo_(patches, L),
        settings_(s),
        dff_(makeDeltaFormFactors(s.resolution)),
        bvh_(buildPatchBvh(patches)),
        slots_(patches, geo_, bvh_.order) {
    const unsigned n = resolveThreads(threads);
    scratch_.resize(n);
    const int res = s.resolution;
    near_ = eps::kHemicubeNearRelative * L;
    base_ = eps::kHemicubeBaseRelative * L;
    for (auto& w : scratch_) {
      w.acc.assign(patches.size(), 0.0);
      w.ids[0].resize(size_t(res) * res);
      w.depth[0].resize(size_t(res) * res);
      for (int f = 1; f < 5; ++f) {
        w.ids[f].resize(size_t(res) * res / 2);
        w.depth[f].resize(size_t(res) * res / 2);
      }
      for (int f = 0; f < 5; ++f) {
        const size_t tiles = size_t(tilesAcross()) * size_t(tilesDown(f));
        w.tileFar[f].resize(tiles);
        w.tileDirty[f].resize(tiles);
      }
    }
  }

  unsigned workers() const override { return unsigned(scratch_.size()); }
  double lastBackfaceFraction(unsigned worker) const override { return scratch_[worker].back; }
  uint64_t lastOcclusionCulls(unsigned worker) const override { return scratch_[worker].culls; }

  uint32_t rowForShare(PatchId i, unsigned worker, double share, FormFactorRow* out) override {
    if (!(share < settings_.sampledRowShare)) {
      row(i, worker, out);
      return 0;
    }
    // Made on first use: a matrix of full rows (Gauss-Seidel) never needs it.
    std::call_once(raysMade_, [&] {
      rays_ = std::make_unique<RayShotRows>(geo_.patches, settings_, geo_.sceneSize, workers());
    });
    Scratch& w = scratch_[worker];
    w.culls = 0;
    uint32_t cast = 0;
    w.back = rays_->row(i, worker, rays_->raysFor(share), out, &cast);
    return cast;
  }

  void row(PatchId i, unsigned worker, FormFactorRow* out) override {
    Scratch& w = scratch_[worker];
    w.touched.clear();
    w.back = 0.0;
    w.culls = 0;
    hemicubeSamples(geo_.patches, settings_, i, &w.samples);
    for (size_t s = 0; s < w.samples.size(); ++s) {
      const HemicubeFrame frame = hemicubeFrame(geo_.patches, i, settings_, int(s));
      render(i, w.samples[s].point, frame, w);
      accumulate(w, w.samples[s].weight);
    }
    gather(w, out);
  }

 private:
  struct Edge {
    glm::dvec2 a, d;  // start and unit direction, pixels
    double dxdy;      // d.x / d.y (0 for a horizontal edge): x moves this much per row
    bool includeTies;
  };
  struct Crossing {  // an edge's start and its x per row, for a run's end
    glm::dvec2 a;
    double dxdy;
  };
  struct Scratch {
    std::vector<Crossing> leftEdges, rightEdges;  // the polygon being rasterised
    std::vector<int> exactRows;
    std::vector<glm::dvec3> local;     // the patch being drawn, hemicube coordinates
    std::vector<uint32_t> pieceStart;  // its pieces in `local`
    std::vector<glm::dvec2> screen;
    std::vector<SubSample> samples;
    std::vector<Edge> edges;
    std::vector<PatchId> ids[5];
    std::vector<float> depth[5];
    std::vector<double> acc;
    std::vector<PatchId> touched;
    std::vector<glm::dvec3> poly, tmp;
    // Per face and 8 x 8 tile: the smallest 1/w drawn (0 while any pixel is empty), recomputed
    // from the pixels when a write has made it stale.
    std::vector<float> tileFar[5];
    std::vector<uint8_t> tileDirty[5];
    std::vector<uint32_t> stack;
    double back = 0.0;
    uint64_t culls = 0;
  };

  static constexpr int kTile = 8;
  // A subtree of at most this many patches is drawn as a run, without testing its nodes or its
  // patches for occlusion (each polygon still is): below that the tests cost more than they save
  // (bench/hemicube_bench and pandora, docs/measurements.md).
  static constexpr uint32_t kGroup = 64;
  int tilesAcross() const { return (settings_.resolution + kTile - 1) / kTile; }
  int tilesDown(int f) const {
    const int h = f == 0 ? settings_.resolution : settings_.resolution / 2;
    return (h + kTile - 1) / kTile;
  }

  // Frustum planes per face, in that face's (u, v, w): |u| <= w, and |v| <= w on the top face
  // or 0 <= v <= w on the sides; all faces w >= near. A sphere (centre qc in face coordinates,
  // radius r) wholly outside one of them is not on the face (planes through the apex have
  // |normal| = sqrt 2).
  static bool sphereInFrustum(int f, const glm::dvec3& qc, double r) {
    const double invSqrt2 = std::numbers::sqrt2 / 2.0;
    if ((qc.z - qc.x) * invSqrt2 < -r || (qc.z + qc.x) * invSqrt2 < -r) return false;
    if ((qc.z - qc.y) * invSqrt2 < -r) return false;
    return f == 0 ? (qc.z + qc.y) * invSqrt2 >= -r : qc.y >= -r;
  }

  // True when nothing inside the sphere can change a pixel of face f: every pixel centre its
  // screen rectangle could hold already has a depth 1/w beyond the sphere's nearest 1/w. The
  // rectangle bounds u/w and v/w over the sphere's bounding box (w > 0 there, so each ratio is
  // extreme at a corner of the box), widened by a pixel against rounding.
  bool hiddenOnFace(int f, const glm::dvec3& qc, double r, Scratch& w) const {
    const double wmin = qc.z - r;
    if (wmin <= near_) return false;
    const double wmax = qc.z + r;
    const double umin = qc.x - r, umax = qc.x + r, vmin = qc.y - r, vmax = qc.y + r;
    const double ulo = umin / (umin < 0 ? wmin : wmax), uhi = umax / (umax > 0 ? wmin : wmax);
    const double vlo = vmin / (vmin < 0 ? wmin : wmax), vhi = vmax / (vmax > 0 ? wmin : wmax);
    const int res = settings_.resolution, H = f == 0 ? res : res / 2;
    const double half = 0.5 * res;
    const double vOffset = f == 0 ? 1.0 : 0.0;
    // A sphere reaching almost to the near plane projects to ratios far beyond the face: clamped
    // before they become ints (UBSan found int(floor) at -2^31 in a refined closed room).
    auto pixel = [res](double v) { return floorToInt(std::clamp(v, -2.0, res + 2.0)); };
    const int x0 = std::max(0, pixel((ulo + 1.0) * half - 0.5) - 1);
    const int x1 = std::min(res - 1, pixel((uhi + 1.0) * half - 0.5) + 1);
    const int y0 = std::max(0, pixel((vlo + vOffset) * half - 0.5) - 1);
    const int y1 = std::min(H - 1, pixel((vhi + vOffset) * half - 0.5) + 1);
    if (x0 > x1 || y0 > y1) return true;  // no pixel centre of this face is inside it
    // Nothing drawn is replaced unless its 1/w is below the sphere's nearest, 1 / wmin.
    return rectHidden(f, x0, x1, y0, y1, 1.0 / wmin, w);
  }

  // True when every pixel of face f in [x0, x1] x [y0, y1] holds a 1/w beyond `nearest`: nothing
  // whose 1/w is at most `nearest` can write there. The margin covers the rounding of a pixel's
  // 1/w (~1e-16 relative) and of the float store.
  bool rectHidden(int f, int x0, int x1, int y0, int y1, double nearest, Scratch& w) const {
    if (!settings_.occlusionCull) return false;
    const int res = settings_.resolution, H = f == 0 ? res : res / 2;
    const float bound = float(nearest * (1.0 + eps::kOcclusionCullMargin));
    const int across = tilesAcross();
    auto farthest = [&](int tx, int ty) {
      const size_t t = size_t(ty) * across + tx;
      if (w.tileDirty[f][t]) {
        w.tileFar[f][t] = tileMin(w.depth[f].data(), res, H, tx, ty);
        w.tileDirty[f][t] = 0;
      }
      return w.tileFar[f][t];
    };
    for (int ty = y0 / kTile; ty <= y1 / kTile; ++ty)
      for (int tx = x0 / kTile; tx <= x1 / kTile; ++tx)
        if (farthest(tx, ty) < bound) return false;
    ++w.culls;
    return true;
  }

  // The smallest depth in tile (tx, ty) of a res-wide face H rows high. A whole tile keeps one
  // running minimum per column, so the compiler can take the eight at once (one dependent
  // chain of 64 minimums was 7% of a Cornell bake's form factors).
  static float tileMin(const float* depth, int res, int H, int tx, int ty) {
    const int x0 = tx * kTile, y0 = ty * kTile;
    float far = std::numeric_limits<float>::infinity();
    if (x0 + kTile <= res && y0 + kTile <= H) {
      float column[kTile];
      std::fill(column, column + kTile, far);
      for (int y = y0; y < y0 + kTile; ++y) {
        const float* row = depth + size_t(y) * res + x0;
        for (int x = 0; x < kTile; ++x) column[x] = std::min(column[x], row[x]);
      }
      for (int x = 0; x < kTile; ++x) far = std::min(far, column[x]);
      return far;
    }
    for (int y = y0; y < std::min(H, y0 + kTile); ++y)
      for (int x = x0; x < std::min(res, x0 + kTile); ++x)
        far = std::min(far, depth[size_t(y) * res + x]);
    return far;
  }

  // Whether a sphere may change any face: above the base, in some face's frustum and not hidden
  // there.
  bool sphereMayShow(const glm::dvec3& q, double r, Scratch& w) const {
    if (q.z + r <= base_) return false;  // wholly below the base
    for (int f = 0; f < 5; ++f) {
      const glm::dvec3 qc = toFace(f, q);
      if (sphereInFrustum(f, qc, r) && !hiddenOnFace(f, qc, r, w)) return true;
    }
    return false;
  }

  void render(PatchId self, const glm::dvec3& eye, const HemicubeFrame& fr, Scratch& w) {
    for (int f = 0; f < 5; ++f) {
      std::fill(w.ids[f].begin(), w.ids[f].end(), kInvalidPatch);
      std::fill(w.depth[f].begin(), w.depth[f].end(), 0.0f);
      std::fill(w.tileFar[f].begin(), w.tileFar[f].end(), 0.0f);
      std::fill(w.tileDirty[f].begin(), w.tileDirty[f].end(), uint8_t(0));
    }
    if (bvh_.empty()) return;
    const SurfaceId ownSurface = geo_.patches.surface[self];
    auto local = [&](const glm::dvec3& p) {
      const glm::dvec3 c = p - eye;
      return glm::dvec3{glm::dot(c, fr.t), glm::dot(c, fr.b), glm::dot(c, fr.n)};
    };
    // Front to back: the nearer child is drawn first, so what it hides is culled.
    w.stack.assign(1, 0u);
    while (!w.stack.empty()) {
      const uint32_t n = w.stack.back();
      w.stack.pop_back();
      if (!sphereMayShow(local(bvh_.centre[n]), bvh_.radius[n], w)) continue;
      if (!bvh_.leaf[n] && bvh_.size[n] > kGroup) {
        // The child on the eye's side of the split (along the axis that separates the two
        // children's centres most) first.
        const uint32_t a = bvh_.first[n], b = bvh_.second[n];
        const bool aFirst = (eye[bvh_.axis[n]] <= bvh_.split[n]) == bvh_.firstBelow[n];
        w.stack.push_back(aFirst ? b : a);
        w.stack.push_back(aFirst ? a : b);
        continue;
      }
      for (uint32_t k = bvh_.start[n]; k < bvh_.start[n] + bvh_.size[n]; ++k) {
        if (slots_.surface[k] == ownSurface) continue;  // coplanar with the eye: F = 0
        drawPatch(k, local(slots_.centre[k]), eye, fr, w);
      }
    }
  }

  // The patch in slot k (its sphere's centre q in hemicube coordinates) into every face it may
  // change.
  void drawPatch(uint32_t k, const glm::dvec3& q, const glm::dvec3& eye, const HemicubeFrame& fr,
                 Scratch& w) {
    const int res = settings_.resolution;
    static const Plane kSides[4] = {{-1, 0, 1, 0}, {1, 0, 1, 0}, {0, -1, 1, 0}, {0, 1, 1, 0}};
    const Plane sideBase{0, 1, 0, -base_};
    const Plane nearPlane{0, 0, 1, -near_};
    const double r = slots_.radius[k];
    if (q.z + r <= base_) return;  // wholly below the base
    bool transformed = false;
    const glm::dvec3& normal = slots_.normal[k];
    const bool front = glm::dot(normal, eye - slots_.centre[k]) > 0.0;
    const PatchId id = front ? bvh_.order[k] : kBackFace;
    for (int f = 0; f < 5; ++f) {
      const glm::dvec3 qc = toFace(f, q);
      if (!sphereInFrustum(f, qc, r)) continue;
      if (!transformed) {
        transformPatch(k, eye, fr, w);
        transformed = true;
      }
      const glm::dvec3 nf = toFace(
          f, glm::dvec3(glm::dot(normal, fr.t), glm::dot(normal, fr.b), glm::dot(normal, fr.n)));
      for (size_t piece = 0; piece + 1 < w.pieceStart.size(); ++piece) {
        w.poly.clear();
        // Bit per clip plane (kSides in order, the side faces' base, the near plane) that some
        // vertex is outside of. Only those planes are clipped against: clipping a convex polygon
        // by a plane all its vertices are inside leaves it as it is, and the vertices clipping
        // adds lie between the original ones. No bit is the common case, and leaves the
        // polygon's edges exactly as its neighbours see them.
        unsigned outside = 0;
        for (uint32_t v = w.pieceStart[piece]; v < w.pieceStart[piece + 1]; ++v) {
          const glm::dvec3 p = toFace(f, w.local[v]);
          w.poly.push_back(p);
          outside |= (p.z - p.x < 0 ? 1u : 0u) | (p.z + p.x < 0 ? 2u : 0u) |
                     (p.z - p.y < 0 ? 4u : 0u) | (p.z + p.y < 0 ? 8u : 0u) |
                     (p.y < base_ ? 16u : 0u) | (p.z < near_ ? 32u : 0u);
        }
        // The top face has no base plane; the sides stop at it instead of at v >= -w.
        outside &= f == 0 ? ~16u : ~8u;
        if (outside != 0) {
          for (int pl = 0; pl < 4 && w.poly.size() >= 3; ++pl)
            if (outside & (1u << pl)) clip(kSides[pl], w.poly, w.tmp);
          if (w.poly.size() >= 3 && (outside & 16u)) clip(sideBase, w.poly, w.tmp);
          if (w.poly.size() >= 3 && (outside & 32u)) clip(nearPlane, w.poly, w.tmp);
          if (w.poly.size() < 3) continue;
        }
        rasterise(f, res, nf, id, w);
      }
    }
  }

  // Pieces of the patch in slot k in hemicube coordinates, into w.local / w.pieceStart.
  void transformPatch(uint32_t k, const glm::dvec3& eye, const HemicubeFrame& fr, Scratch& w) {
    w.local.clear();
    w.pieceStart.clear();
    for (uint32_t q = slots_.pieceOffsets[k]; q < slots_.pieceOffsets[k + 1]; ++q) {
      w.pieceStart.push_back(uint32_t(w.local.size()));
      for (uint32_t v = slots_.vertexOffsets[q]; v < slots_.vertexOffsets[q + 1]; ++v) {
        const glm::dvec3 d = slots_.vertices[v] - eye;
        w.local.push_back({glm::dot(d, fr.t), glm::dot(d, fr.b), glm::dot(d, fr.n)});
      }
    }
    w.pieceStart.push_back(uint32_t(w.local.size()));
  }

  static void clip(const Plane& pl, std::vector<glm::dvec3>& poly, std::vector<glm::dvec3>& tmp) {
    tmp.clear();
    const size_t n = poly.size();
    for (size_t k = 0; k < n; ++k) {
      const glm::dvec3& a = poly[k];
      const glm::dvec3& b = poly[(k + 1) % n];
      const double da = pl.a * a.x + pl.b * a.y + pl.c * a.z + pl.d;
      const double db = pl.a * b.x + pl.b * b.y + pl.c * b.z + pl.d;
      if (da >= 0) tmp.push_back(a);
      if ((da >= 0) != (db >= 0)) {
        // Intersect from the inside endpoint so both neighbours of a shared edge agree.
        const bool aIn = da >= 0;
        const glm::dvec3& in = aIn ? a : b;
        const glm::dvec3& outp = aIn ? b : a;
        const double di = aIn ? da : db, dout = aIn ? db : da;
        tmp.push_back(in + (di / (di - dout)) * (outp - in));
      }
    }
    poly.swap(tmp);
  }

  void rasterise(int f, int res, const glm::dvec3& nf, PatchId id, Scratch& w) {
    const int W = res, H = f == 0 ? res : res / 2;
    const double half = 0.5 * res;
    // Project to pixel coordinates: sx = (u/w + 1) res/2; sy = (v/w + 1) res/2 (top) or
    // (v/w) res/2 (sides).
    w.screen.clear();
    for (const glm::dvec3& p : w.poly)
      w.screen.push_back({(p.x / p.z + 1.0) * half, (f == 0 ? p.y / p.z + 1.0 : p.y / p.z) * half});
    const size_t n = w.screen.size();
    double area2 = 0.0;
    for (size_t k = 0; k < n; ++k) {
      const glm::dvec2& a = w.screen[k];
      const glm::dvec2& b = w.screen[(k + 1) % n];
      area2 += a.x * b.y - b.x * a.y;
    }
    if (std::abs(area2) <= eps::kMicroEdge * eps::kMicroEdge) return;
    if (area2 < 0.0) std::reverse(w.screen.begin(), w.screen.end());
    // Depth plane: nf . (w u', w v', w) = D  =>  1/w = (nf.x u' + nf.y v' + nf.z) / D.
    const double D = glm::dot(nf, w.poly[0]);
    if (D == 0.0) return;  // edge-on: covers no area
    const double invD = 1.0 / D;
    // Back faces lose depth ties: at a silhouette edge the front and the back face meet at equal
    // depth, and the pixel must go to the front one (numeric.h kBackFaceDepthBias).
    const double depthScale = id == kBackFace ? 1.0 - eps::kBackFaceDepthBias : 1.0;
    glm::dvec2 lo(1e300), hi(-1e300);
    for (const glm::dvec2& s : w.screen) {
      lo = glm::min(lo, s);
      hi = glm::max(hi, s);
    }
    const int x0 = std::max(0, ceilToInt(lo.x - 0.5)), x1 = std::min(W - 1, floorToInt(hi.x - 0.5));
    const int y0 = std::max(0, ceilToInt(lo.y - 0.5)), y1 = std::min(H - 1, floorToInt(hi.y - 0.5));
    if (x0 > x1 || y0 > y1) return;
    // Hidden behind what is drawn (the polygon's nearest 1/w is at a vertex: w is affine on it)?
    // (1/z falls as z grows, and division rounds monotonically: the largest 1/z is 1/(least z).)
    double zMin = w.poly[0].z;
    for (const glm::dvec3& p : w.poly) zMin = std::min(zMin, p.z);
    const double nearest = std::max(0.0, 1.0 / zMin);
    if (rectHidden(f, x0, x1, y0, y1, nearest, w)) return;

    // Edges as signed distances: dist(p) = ((b - a) x (p - a)) / |b - a|, positive inside. A
    // pixel centre within kEdgeTie pixels of an edge is *on* it and goes to the polygon whose
    // edge runs down (or, horizontally, left): the neighbour across a shared edge runs the other
    // way and takes the pixels this one leaves. The tolerance makes that hold for edges whose
    // two copies differ by rounding (a crease between two surfaces, a T-junction along it).
    w.edges.clear();
    for (size_t k = 0; k < n; ++k) {
      const glm::dvec2 a = w.screen[k], b = w.screen[(k + 1) % n];
      const glm::dvec2 d = b - a;
      const double len = glm::length(d);
      // Clipping a corner that lies within rounding of a clip plane leaves edges of 1e-7 px and
      // less, whose direction is noise: as a half-plane such an edge could reject the whole
      // polygon. It is not tested (its vertices stay, so no other edge moves); the polygon is
      // convex, so the neglected constraint adds at most a micro-sliver at that vertex.
      if (len < eps::kMicroEdge) continue;
      const double flat = eps::kEdgeDirection * len;
      const bool includeTies = d.y < -flat || (std::abs(d.y) <= flat && d.x < 0.0);
      const glm::dvec2 u = d / len;
      w.edges.push_back({a, u, u.y == 0.0 ? 0.0 : u.x / u.y, includeTies});
    }
    if (w.edges.size() < 3) return;
    // What each row needs, once per polygon: the edges that bound its run on the left (running
    // down) and on the right (up), horizontal ones bounding neither, and the rows whose centre
    // lies within kSafe of a vertex (a vertex at height y can be that close only to the centre
    // of row floor(y), at floor(y) + 0.5).
    w.leftEdges.clear();
    w.rightEdges.clear();
    for (const Edge& e : w.edges)
      if (e.d.y != 0.0) (e.d.y < 0.0 ? w.leftEdges : w.rightEdges).push_back({e.a, e.dxdy});
    w.exactRows.clear();
    for (const glm::dvec2& v : w.screen) {
      const int y = floorToInt(v.y);
      if (std::abs(v.y - (y + 0.5)) < kSafe) w.exactRows.push_back(y);
    }
    std::vector<PatchId>& ids = w.ids[f];
    std::vector<float>& depth = w.depth[f];
    const double du = 2.0 / res;
    // 1/w along a row is affine in x: invw(x) = ax * (x + 0.5) + row term.
    const double ax = nf.x * du * invD * depthScale;
    auto inside = [&](double px, double py) {
      for (const Edge& e : w.edges) {
        const double dist = e.d.x * (py - e.a.y) - e.d.y * (px - e.a.x);
        if (dist < -eps::kEdgeTie || (dist <= eps::kEdgeTie && !e.includeTies)) return false;
      }
      return true;
    };
    for (int y = y0; y <= y1; ++y) {
      const double py = y + 0.5;
      // The polygon is convex, so its pixels in a row are one run. Its approximate ends come from
      // the edges' crossings of the row; only the pixels at the two ends are tested exactly.
      double xl = lo.x, xr = hi.x;
      for (const Crossing& e : w.leftEdges) xl = std::max(xl, e.a.x + (py - e.a.y) * e.dxdy);
      for (const Crossing& e : w.rightEdges) xr = std::min(xr, e.a.x + (py - e.a.y) * e.dxdy);
      int left = ceilToInt(xl - 0.5), right = floorToInt(xr - 0.5);
      // The crossings are exact to ~1e-12 px; the exact test (with its tie rule) is needed only
      // for a centre within kSafe of a run end, or on a row within kSafe of a vertex.
      const bool exact = std::find(w.exactRows.begin(), w.exactRows.end(), y) != w.exactRows.end();
      if (exact || left + 0.5 - xl < kSafe || xl - (left - 0.5) < kSafe ||
          xr - (right + 0.5) < kSafe || (right + 1.5) - xr < kSafe) {
        left = std::max(x0, left - 1);
        right = std::min(x1, right + 1);
        while (left <= right && !inside(left + 0.5, py)) ++left;
        while (right >= left && !inside(right + 0.5, py)) --right;
      } else {
        left = std::max(x0, left);
        right = std::min(x1, right);
      }
      if (left > right) continue;
      const double vp = f == 0 ? py * du - 1.0 : py * du;
      const double rowTerm = (nf.y * vp + nf.z - nf.x) * invD * depthScale;
      PatchId* idRow = &ids[size_t(y) * W];
      float* depthRow = &depth[size_t(y) * W];
      uint8_t* dirtyRow = &w.tileDirty[f][size_t(y / kTile) * tilesAcross()];
      for (int tx = left / kTile; tx <= right / kTile; ++tx) dirtyRow[tx] = 1;
      for (int x = left; x <= right; ++x) {
        const float invw = float(ax * (x + 0.5) + rowTerm);
        if (invw > depthRow[x]) {
          depthRow[x] = invw;
          idRow[x] = id;
        }
      }
    }
  }

  static constexpr double kSafe = eps::kExactEdgeBand;

  void accumulate(Scratch& w, double weight) {
    const int res = settings_.resolution;
    for (int f = 0; f < 5; ++f) {
      const std::vector<double>& table = f == 0 ? dff_.top : dff_.side;
      const std::vector<PatchId>& ids = w.ids[f];
      const size_t count = f == 0 ? size_t(res) * res : size_t(res) * res / 2;
      // A patch covers runs of pixels: whether it is new to this row of form factors is asked
      // once per run (acc is above 0 after its first pixel, each delta form factor being so),
      // and a run's sum is kept in a register, stored when the run ends: the same additions in
      // the same order, without each pixel waiting for the last one's store.
      PatchId last = kInvalidPatch;
      double run = 0.0;  // acc[last], up to date
      for (size_t k = 0; k < count; ++k) {
        const PatchId id = ids[k];
        if (id == kInvalidPatch) continue;
        if (id == kBackFace) {
          w.back += weight * table[k];
          continue;
        }
        if (id != last) {
          if (last != kInvalidPatch) w.acc[last] = run;
          if (w.acc[id] == 0.0) w.touched.push_back(id);
          last = id;
          run = w.acc[id];
        }
        run += weight * table[k];
      }
      if (last != kInvalidPatch) w.acc[last] = run;
    }
  }

  static void gather(Scratch& w, FormFactorRow* out) {
    out->clear();
    std::sort(w.touched.begin(), w.touched.end());
    for (PatchId j : w.touched) {
      out->push_back({j, w.acc[j]});
      w.acc[j] = 0.0;
    }
  }

  PatchGeometry geo_;
  FormFactorSettings settings_;
  DeltaFormFactors dff_;
  PatchBvh bvh_;
  PatchSlots slots_;
  std::vector<Scratch> scratch_;
  double near_ = 0.0, base_ = 0.0;
  std::once_flag raysMade_;
  std::unique_ptr<RayShotRows> rays_;
};

}  // namespace

std::unique_ptr<FormFactorEngine> makeSoftwareHemicube(const EngineArgs& a) {
  return std::make_unique<SoftwareHemicube>(a.patches, a.settings, a.sceneSize, a.threads);
}

}  // namespace baker
