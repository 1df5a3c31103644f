// libbaker_image_io.so: the only code that calls OpenImageIO (image_io_module.h says why).
#include "lightmap/image_io_module.h"

#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <string>

namespace {

int fail(char* error, size_t errorSize, const std::string& what) {
  std::snprintf(error, errorSize, "%s", what.c_str());
  return 1;
}

}  // namespace

extern "C" __attribute__((visibility("default"))) int baker_write_image(const char* path, int w,
                                                                        int h, const void* pixels,
                                                                        int isFloat, char* error,
                                                                        size_t errorSize) {
  auto out = OIIO::ImageOutput::create(path);
  if (!out)
    return fail(error, errorSize, "OpenImageIO has no writer for this format: " + OIIO::geterror());
  const OIIO::TypeDesc type = isFloat ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8;
  OIIO::ImageSpec spec(w, h, 3, type);
  if (isFloat) {
    spec.attribute("compression", "zip");
    spec.attribute("oiio:ColorSpace", "Linear");
  } else {
    spec.attribute("oiio:ColorSpace", "sRGB");
    // zlib level 3, not OpenImageIO's 6: the preview's PNG is on the bake's critical path, and
    // on the Cornell box 3 wrote the images in 0.26 s instead of 0.31 s for files 25% larger.
    spec.attribute("png:compressionLevel", 3);
  }
  if (!out->open(path, spec) || !out->write_image(type, pixels) || !out->close())
    return fail(error, errorSize, "could not be written: " + out->geterror());
  return 0;
}

// Keeps the definition and the interface's type in step: a mismatch fails to compile.
[[maybe_unused]] static const BakerWriteImageFn kChecked = &baker_write_image;
