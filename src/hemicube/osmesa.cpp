// The hemicube drawn by OSMesa (Mesa's llvmpipe, in-process, no display): each patch's id + 1
// as a 24-bit colour, flat, with no lighting, blending, dithering, multisampling or texturing,
// so that glReadPixels returns the ids exactly. Front faces are drawn with their ids; back
// faces in a second pass with a reserved colour (they occlude and receive nothing, as in the
// software hemicube). The delta-form-factor table and the accumulation are the software one's.
//
// One GL context, so one worker: llvmpipe spreads each frame's rasterisation over its own
// threads (LP_NUM_THREADS). Vertices are stored in float relative to the level's centre, and
// the eye offset is formed in double before the cast, so levels far from the origin keep their
// precision. Depth is 24-bit with near = 1e-4 L: geometry nearer than that to a hemicube's
// centre is clipped (the software rasteriser has no such limit).
#include <fmt/format.h>

#include <algorithm>
#include <mutex>

#include "common/error.h"
#include "common/gl_api.h"
#include "common/numeric.h"
#include "hemicube/engine_common.h"

namespace baker {
namespace {

constexpr uint32_t kBackColour = 0xFFFFFFu;

class OsmesaHemicube final : public FormFactorEngine {
 public:
  OsmesaHemicube(const Patches& patches, const FormFactorSettings& s, double L)
      : gl_(glApi()), geo_(patches, L), settings_(s), dff_(makeDeltaFormFactors(s.resolution)) {
    if (patches.size() + 1 >= kBackColour)
      throw ComputeError(
          "", fmt::format("OSMesa ids are 24-bit: {} patches is too many", patches.size()));
    ctx_ = gl_.OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
    if (!ctx_) throw ComputeError("", "OSMesa could not create a rendering context");
    const int res = s.resolution;
    pixels_.resize(size_t(res) * res);
    acc_.assign(patches.size(), 0.0);
    // Scene centre: float coordinates relative to it.
    glm::dvec3 lo(1e300), hi(-1e300);
    for (const glm::dvec3& v : patches.vertices) {
      lo = glm::min(lo, v);
      hi = glm::max(hi, v);
    }
    centre_ = patches.vertices.empty() ? glm::dvec3(0.0) : 0.5 * (lo + hi);
    std::vector<uint32_t> patchFirstVertex(patches.size() + 1, 0);
    for (PatchId p = 0; p < patches.size(); ++p) {
      patchFirstVertex[p] = uint32_t(xyz_.size() / 3);
      const uint32_t colour = p + 1;
      for (uint32_t q = patches.pieceOffsets[p]; q < patches.pieceOffsets[p + 1]; ++q) {
        const uint32_t v0 = patches.vertexOffsets[q], v1 = patches.vertexOffsets[q + 1];
        for (uint32_t v = v0 + 1; v + 1 < v1; ++v)
          for (uint32_t k : {v0, v, v + 1}) {
            const glm::dvec3 r = patches.vertices[k] - centre_;
            xyz_.insert(xyz_.end(), {float(r.x), float(r.y), float(r.z)});
            rgb_.insert(rgb_.end(), {uint8_t(colour), uint8_t(colour >> 8), uint8_t(colour >> 16)});
          }
      }
    }
    patchFirstVertex[patches.size()] = uint32_t(xyz_.size() / 3);
    // Patches are stored surface by surface, so each surface's triangles are one range.
    for (uint32_t off : patches.surfacePatchOffsets)
      surfaceFirstVertex_.push_back(patchFirstVertex[off]);
    back_.assign(rgb_.size(), 0xFF);
    near_ = eps::kDepthBufferNearRelative * L;
    far_ = 1.05 * L + near_;
  }
  ~OsmesaHemicube() override {
    if (ctx_) gl_.OSMesaDestroyContext(ctx_);
  }

  unsigned workers() const override { return 1; }
  double lastBackfaceFraction(unsigned) const override { return back_fraction_; }

  void row(PatchId i, unsigned, FormFactorRow* out) override {
    const int res = settings_.resolution;
    if (!gl_.OSMesaMakeCurrent(ctx_, pixels_.data(), GL_UNSIGNED_BYTE, res, res))
      throw ComputeError("", "OSMesa could not make its context current");
    gl_.glDisable(GL_LIGHTING);
    gl_.glDisable(GL_BLEND);
    gl_.glDisable(GL_DITHER);
    gl_.glDisable(GL_TEXTURE_2D);
    gl_.glDisable(GL_MULTISAMPLE);
    gl_.glShadeModel(GL_FLAT);
    gl_.glEnable(GL_DEPTH_TEST);
    gl_.glDepthFunc(GL_LESS);
    gl_.glEnable(GL_CULL_FACE);
    // Eye space is (u, v, -w): a reflection of the right-handed face frame (u, v, w), so a
    // counter-clockwise front face arrives clockwise on screen.
    gl_.glFrontFace(GL_CW);
    gl_.glEnableClientState(GL_VERTEX_ARRAY);
    gl_.glEnableClientState(GL_COLOR_ARRAY);
    gl_.glVertexPointer(3, GL_FLOAT, 0, xyz_.data());
    gl_.glClearColor(0, 0, 0, 0);
    touched_.clear();
    back_fraction_ = 0.0;
    hemicubeSamples(geo_.patches, settings_, i, &samples_);
    const SurfaceId own = geo_.patches.surface[i];
    const GLint skipBegin = GLint(surfaceFirstVertex_[own]),
                skipEnd = GLint(surfaceFirstVertex_[own + 1]);
    const GLint total = GLint(xyz_.size() / 3);
    for (size_t s = 0; s < samples_.size(); ++s) {
      const glm::dvec3 eye = samples_[s].point;
      const double weight = samples_[s].weight;
      const HemicubeFrame fr = hemicubeFrame(geo_.patches, i, settings_, int(s));
      const glm::dvec3 axes[5][3] = {{fr.t, fr.b, fr.n},
                                     {fr.b, fr.n, fr.t},
                                     {-fr.b, fr.n, -fr.t},
                                     {-fr.t, fr.n, fr.b},
                                     {fr.t, fr.n, -fr.b}};
      for (int f = 0; f < 5; ++f) {
        const int H = f == 0 ? res : res / 2;
        gl_.glViewport(0, 0, res, H);
        gl_.glMatrixMode(GL_PROJECTION);
        gl_.glLoadIdentity();
        gl_.glFrustum(-near_, near_, f == 0 ? -near_ : 0.0, near_, near_, far_);
        gl_.glMatrixMode(GL_MODELVIEW);
        // Eye coordinates (u, v, -w): rows of the face frame, after moving the eye to the origin.
        const glm::dvec3 &u = axes[f][0], &v = axes[f][1], &w = axes[f][2];
        const glm::dvec3 e = eye - centre_;
        const GLfloat m[16] = {float(u.x),
                               float(v.x),
                               float(-w.x),
                               0,
                               float(u.y),
                               float(v.y),
                               float(-w.y),
                               0,
                               float(u.z),
                               float(v.z),
                               float(-w.z),
                               0,
                               float(-glm::dot(u, e)),
                               float(-glm::dot(v, e)),
                               float(glm::dot(w, e)),
                               1};
        gl_.glLoadMatrixf(m);
        gl_.glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        // Front faces with their ids, then back faces in the reserved colour.
        for (int pass = 0; pass < 2; ++pass) {
          gl_.glCullFace(pass == 0 ? GL_BACK : GL_FRONT);
          // Back faces lose depth ties at shared silhouette edges (as in the software hemicube).
          if (pass == 1) {
            gl_.glEnable(GL_POLYGON_OFFSET_FILL);
            gl_.glPolygonOffset(1.0f, 4.0f);
          } else {
            gl_.glDisable(GL_POLYGON_OFFSET_FILL);
          }
          gl_.glColorPointer(3, GL_UNSIGNED_BYTE, 0, pass == 0 ? rgb_.data() : back_.data());
          if (skipBegin > 0) gl_.glDrawArrays(GL_TRIANGLES, 0, skipBegin);
          if (total > skipEnd) gl_.glDrawArrays(GL_TRIANGLES, skipEnd, total - skipEnd);
        }
        gl_.glReadPixels(0, 0, res, H, GL_RGBA, GL_UNSIGNED_BYTE, pixels_.data());
        const std::vector<double>& table = f == 0 ? dff_.top : dff_.side;
        const unsigned char* px = reinterpret_cast<const unsigned char*>(pixels_.data());
        for (size_t k = 0, n = size_t(res) * H; k < n; ++k) {
          const uint32_t c = px[4 * k] | (px[4 * k + 1] << 8) | (px[4 * k + 2] << 16);
          if (c == 0) continue;
          if (c == kBackColour) {
            back_fraction_ += table[k] * weight;
            continue;
          }
          const PatchId j = c - 1;
          if (j >= acc_.size())
            throw InvariantError("OSMesa returned a colour that is no patch id");
          if (acc_[j] == 0.0) touched_.push_back(j);
          acc_[j] += table[k] * weight;
        }
      }
    }
    gl_.glFinish();
    out->clear();
    std::sort(touched_.begin(), touched_.end());
    for (PatchId j : touched_) {
      out->push_back({j, acc_[j]});
      acc_[j] = 0.0;
    }
  }

 private:
  const GlApi& gl_;  // libOSMesa's entry points, loaded by the first engine made
  PatchGeometry geo_;
  FormFactorSettings settings_;
  DeltaFormFactors dff_;
  OSMesaContext ctx_ = nullptr;
  std::vector<uint32_t> pixels_;
  std::vector<float> xyz_;
  std::vector<uint8_t> rgb_, back_;
  std::vector<uint32_t> surfaceFirstVertex_;  // per surface: first vertex of its triangles
  std::vector<double> acc_;
  std::vector<PatchId> touched_;
  std::vector<SubSample> samples_;
  glm::dvec3 centre_{0.0};
  double near_ = 0.0, far_ = 1.0, back_fraction_ = 0.0;
};

}  // namespace

// llvmpipe draws with its own threads (LP_NUM_THREADS); a.threads does not apply.
std::unique_ptr<FormFactorEngine> makeOsmesaHemicube(const EngineArgs& a) {
  return std::make_unique<OsmesaHemicube>(a.patches, a.settings, a.sceneSize);
}

}  // namespace baker
