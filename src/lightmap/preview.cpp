// preview.png: the baked level drawn by OSMesa (Mesa's llvmpipe, in-process, no display) with
// fixed-function GL: each surface textured with the tone-mapped B atlas on its lightmap UVs, no
// lighting (the light is in the texture), depth test, back faces culled so a camera outside a
// closed room sees in. Drawn at twice the size and averaged 2 x 2 down (supersampling).
#include <fmt/format.h>

#include <glm/gtc/matrix_transform.hpp>
#include <glm/gtc/type_ptr.hpp>

#include "common/error.h"
#include "common/gl_api.h"
#include "common/numeric.h"
#include "lightmap/lightmap.h"

namespace baker {

std::string renderPreview(const Level& level, const Surfaces& surfaces, const Lightmaps& maps,
                          const std::vector<std::vector<uint8_t>>& bakedPages, int width,
                          int height, std::vector<uint8_t>* rgb) {
  const int W = 2 * width, H = 2 * height;
  const glm::dvec3 centre = 0.5 * (level.boundsMin + level.boundsMax);
  const double L = std::max(level.size(), eps::kTinyPositive);
  glm::dvec3 eye, forward, up(0.0, 1.0, 0.0);
  double yfov = 1.3;  // 75 degrees
  std::string view;
  if (!level.cameras.empty() && level.cameras[0].perspective) {
    const Camera& c = level.cameras[0];
    eye = c.position;
    forward = c.forward;
    up = c.up;
    yfov = c.yfov;
    view = fmt::format("camera '{}'", c.name);
  } else {
    // No (perspective) camera: stand at the centre of the bounds and look along the longer
    // horizontal axis (glTF is +Y up), so an interior shows its room and an object shows itself.
    const glm::dvec3 ext = level.boundsMax - level.boundsMin;
    forward = ext.x >= ext.z ? glm::dvec3(-1, 0, 0) : glm::dvec3(0, 0, -1);
    eye = centre;
    view = fmt::format(
        "no perspective camera in the level: from the centre of its bounds looking along {}",
        ext.x >= ext.z ? "-X" : "-Z");
  }

  const GlApi& gl = glApi();
  OSMesaContext ctx = gl.OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
  if (!ctx) throw ComputeError("preview.png", "OSMesa could not create a rendering context");
  std::vector<uint8_t> pixels(size_t(W) * H * 4);
  struct Guard {
    const GlApi& gl;
    OSMesaContext c;
    ~Guard() { gl.OSMesaDestroyContext(c); }
  } guard{gl, ctx};
  if (!gl.OSMesaMakeCurrent(ctx, pixels.data(), GL_UNSIGNED_BYTE, W, H))
    throw ComputeError("preview.png", "OSMesa could not make its context current");
  gl.OSMesaPixelStore(OSMESA_Y_UP, 0);  // row 0 at the top, as image files have it
  gl.glViewport(0, 0, W, H);
  gl.glClearColor(0.02f, 0.02f, 0.03f, 1.0f);
  gl.glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  gl.glEnable(GL_DEPTH_TEST);
  gl.glDepthFunc(GL_LEQUAL);
  gl.glEnable(GL_CULL_FACE);
  gl.glCullFace(GL_BACK);
  gl.glFrontFace(GL_CCW);
  gl.glDisable(GL_LIGHTING);
  gl.glEnable(GL_TEXTURE_2D);
  gl.glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_REPLACE);
  gl.glPixelStorei(GL_UNPACK_ALIGNMENT, 1);

  // Depth range from the eye to the far side of the level; near at 1e-4 of the level's size
  // (24-bit depth keeps ~1e-3 relative resolution at the far end).
  const double zNear = eps::kDepthBufferNearRelative * L, zFar = glm::length(eye - centre) + L;
  gl.glMatrixMode(GL_PROJECTION);
  const glm::dmat4 proj = glm::perspective(yfov, double(W) / H, zNear, zFar);
  gl.glLoadMatrixd(glm::value_ptr(proj));
  gl.glMatrixMode(GL_MODELVIEW);
  // Vertices relative to the eye, formed in double, so float keeps precision far from the origin.
  const glm::dmat4 viewM = glm::lookAt(glm::dvec3(0.0), forward, up);
  gl.glLoadMatrixd(glm::value_ptr(viewM));

  std::vector<GLuint> tex(bakedPages.size());
  gl.glGenTextures(GLsizei(tex.size()), tex.data());
  for (size_t p = 0; p < bakedPages.size(); ++p) {
    gl.glBindTexture(GL_TEXTURE_2D, tex[p]);
    gl.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    gl.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    gl.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    gl.glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    gl.glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB, maps.atlasSize, maps.pageHeight[p], 0, GL_RGB,
                    GL_UNSIGNED_BYTE, bakedPages[p].data());
  }
  for (uint32_t page = 0; page < maps.pages; ++page) {
    gl.glBindTexture(GL_TEXTURE_2D, tex[page]);
    gl.glBegin(GL_TRIANGLES);
    for (SurfaceId sid = 0; sid < surfaces.surfaces.size(); ++sid) {
      const SurfaceLightmap& lm = maps.surfaces[sid];
      if (lm.page != page) continue;
      const Surface& s = surfaces.surfaces[sid];
      for (uint32_t t = s.firstTriangle; t < s.firstTriangle + s.triangleCount; ++t)
        for (int k = 0; k < 3; ++k) {
          const glm::dvec3 x = surfaces.corner(level, t, k);
          const glm::dvec2 uv = atlasUV(maps, sid, s.toPlane(x));
          gl.glTexCoord2d(uv.x, uv.y);
          const glm::dvec3 r = x - eye;
          gl.glVertex3d(r.x, r.y, r.z);
        }
    }
    gl.glEnd();
  }
  gl.glFinish();
  const GLenum err = gl.glGetError();
  gl.glDeleteTextures(GLsizei(tex.size()), tex.data());
  if (err != GL_NO_ERROR)
    throw ComputeError("preview.png", fmt::format("OpenGL error {:#x} while drawing", err));

  rgb->assign(size_t(width) * height * 3, 0);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < 3; ++c) {
        int sum = 0;
        for (int dy = 0; dy < 2; ++dy)
          for (int dx = 0; dx < 2; ++dx)
            sum += pixels[(size_t(2 * y + dy) * W + size_t(2 * x + dx)) * 4 + c];
        (*rgb)[(size_t(y) * width + x) * 3 + c] = uint8_t((sum + 2) / 4);
      }
  return view;
}

}  // namespace baker
