// OpenGL through OSMesa, loaded at run time (common/module.h): the software hemicube never needs
// it and the preview only at the end of a bake, but linking libOSMesa costs every process
// 0.06 s of start-up (measured on this project's machine: an empty program linked to it). The
// entry points baker calls are resolved once into GlApi, one member per function, named and
// typed as the function itself (decltype of its declaration in GL/gl.h and GL/osmesa.h), so a
// call reads `gl.glViewport(...)` and is checked as the direct call would be.
#pragma once
#include <GL/gl.h>
#include <GL/osmesa.h>

namespace baker {

#define BAKER_GL_FUNCTIONS(X)                                                                     \
  X(OSMesaCreateContextExt)                                                                       \
  X(OSMesaDestroyContext) X(OSMesaMakeCurrent) X(OSMesaPixelStore) X(glBegin) X(glBindTexture)    \
      X(glClear) X(glClearColor) X(glColorPointer) X(glCullFace) X(glDeleteTextures)              \
          X(glDepthFunc) X(glDisable) X(glDrawArrays) X(glEnable) X(glEnableClientState) X(glEnd) \
              X(glFinish) X(glFrontFace) X(glFrustum) X(glGenTextures) X(glGetError)              \
                  X(glLoadIdentity) X(glLoadMatrixd) X(glLoadMatrixf) X(glMatrixMode)             \
                      X(glPixelStorei) X(glPolygonOffset) X(glReadPixels) X(glShadeModel)         \
                          X(glTexCoord2d) X(glTexEnvi) X(glTexImage2D) X(glTexParameteri)         \
                              X(glVertex3d) X(glVertexPointer) X(glViewport)

struct GlApi {
#define BAKER_GL_MEMBER(name) decltype(&::name) name = nullptr;
  BAKER_GL_FUNCTIONS(BAKER_GL_MEMBER)
#undef BAKER_GL_MEMBER
};

// The entry points, loading libOSMesa first if needed (waiting for a preload). Throws
// ComputeError naming the library when it or one of the functions is missing.
const GlApi& glApi();
// Starts loading libOSMesa on a background thread.
void preloadGl();

}  // namespace baker
