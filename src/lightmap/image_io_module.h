// The C interface between baker and libbaker_image_io.so, the module that holds every call to
// OpenImageIO (see common/module.h for why it is a module). Plain C types only, so the module
// and the program need not agree on anything else.
#pragma once
#include <cstddef>

extern "C" {
// Writes a w x h, 3-channel image to `path`, its format chosen by the extension: 32-bit float
// samples when `isFloat` (EXR, zip-compressed, linear), else 8-bit (PNG, sRGB-encoded).
// Returns 0 when written; otherwise nonzero with OpenImageIO's message in `error`.
using BakerWriteImageFn = int (*)(const char* path, int w, int h, const void* pixels, int isFloat,
                                  char* error, size_t errorSize);
}

inline constexpr const char* kBakerImageIoModule = "libbaker_image_io.so";
inline constexpr const char* kBakerWriteImageSymbol = "baker_write_image";
