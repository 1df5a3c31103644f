#include "common/gl_api.h"

#include <mutex>

#include "common/module.h"

namespace baker {
namespace {

RuntimeModule& osmesaModule() {
  // RTLD_GLOBAL, as linking would have made it: Mesa looks up parts of itself by name.
  static RuntimeModule module(BAKER_OSMESA_LIBRARY, true);
  return module;
}

}  // namespace

void preloadGl() { osmesaModule().preload(); }

const GlApi& glApi() {
  static GlApi api;
  static std::once_flag once;
  std::call_once(once, [] {  // a missing symbol throws, and the next call tries again
#define BAKER_GL_RESOLVE(name) \
  api.name = reinterpret_cast<decltype(api.name)>(osmesaModule().symbol(#name));
    BAKER_GL_FUNCTIONS(BAKER_GL_RESOLVE)
#undef BAKER_GL_RESOLVE
  });
  return api;
}

}  // namespace baker
