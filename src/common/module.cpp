#include "common/module.h"

#include <dlfcn.h>

#include <filesystem>
#include <mutex>
#include <system_error>
#include <thread>
#include <vector>

#include "common/error.h"

namespace baker {

struct RuntimeModule::State {
  std::string file;
  bool global = false;
  std::mutex mutex;
  std::thread loader;
  bool started = false, joined = false;
  void* handle = nullptr;
  std::string path, error;

  void load() {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    std::vector<fs::path> candidates;
    if (fs::path(file).is_absolute()) {
      candidates.push_back(file);
    } else {
      if (!ec) candidates.push_back(exe.parent_path() / file);
      candidates.push_back(fs::path(BAKER_MODULE_DIR) / file);
    }
    for (const fs::path& p : candidates) {
      if (!fs::exists(p, ec)) continue;
      path = p.string();
      // RTLD_NOW: every symbol resolved here, on this thread, not at the first image written.
      handle = dlopen(path.c_str(), RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL));
      if (!handle) error = dlerror();
      return;
    }
    path = candidates.front().string();
    error = fs::path(file).is_absolute()
                ? std::string("not found (is its package installed? scripts/setup.sh installs it)")
                : std::string("not found beside the executable nor in " BAKER_MODULE_DIR
                              " (it is built with baker; was the build directory moved?)");
  }
};

RuntimeModule::RuntimeModule(std::string file, bool global) : state_(std::make_unique<State>()) {
  state_->file = std::move(file);
  state_->global = global;
}

RuntimeModule::~RuntimeModule() {
  if (state_->loader.joinable()) state_->loader.join();
}

void RuntimeModule::preload() {
  std::lock_guard lock(state_->mutex);
  if (state_->started) return;
  state_->started = true;
  state_->loader = std::thread([s = state_.get()] { s->load(); });
}

void* RuntimeModule::symbol(const char* name) {
  preload();
  {
    std::lock_guard lock(state_->mutex);
    if (!state_->joined) {
      state_->loader.join();
      state_->joined = true;
    }
  }
  if (!state_->handle) throw ComputeError(state_->path, "could not be loaded: " + state_->error);
  void* f = dlsym(state_->handle, name);
  if (!f) throw ComputeError(state_->path, std::string("has no symbol ") + name);
  return f;
}

}  // namespace baker
