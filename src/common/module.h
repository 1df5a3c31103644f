// Shared modules loaded at run time, started on a background thread.
//
// Why: OpenImageIO links some 250 shared libraries (GDAL, OpenCV, DCMTK, FFmpeg, ...); a process
// that links it spends 0.36 s in the dynamic loader before main (measured on this project's
// machine: an empty program linked to it takes 0.36 s, one linked to Embree and OpenMesh 0.01 s).
// baker needs it only to write images at the very end of a bake, so its calls live in a module
// (libbaker_image_io.so) that a background thread dlopen()s while the bake computes.
#pragma once
#include <memory>
#include <string>

namespace baker {

class RuntimeModule {
 public:
  // `file` is the module's file name; it is looked for beside the executable, then in the build
  // directory the project was compiled in (where the tests find it). An absolute path is used
  // as it is (a system library). `global`: RTLD_GLOBAL, its symbols visible to later loads.
  explicit RuntimeModule(std::string file, bool global = false);
  ~RuntimeModule();  // waits for its load if asked for (exiting mid-dlopen is undefined)
  RuntimeModule(const RuntimeModule&) = delete;
  RuntimeModule& operator=(const RuntimeModule&) = delete;

  // Starts loading on the background thread all modules share, after the modules asked for
  // before it; later calls do nothing.
  void preload();
  // The named symbol; waits for the load (starting it if needed). Throws ComputeError naming
  // the module's path and the loader's message when the module or the symbol is missing.
  void* symbol(const char* name);

  struct State;  // module.cpp's (its one loader thread works on it)

 private:
  std::unique_ptr<State> state_;
};

}  // namespace baker
