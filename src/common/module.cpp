#include "common/module.h"

#include <dlfcn.h>

#include <condition_variable>
#include <deque>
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
  bool started = false, done = false;  // under the loader's mutex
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

namespace {

// One thread loads every module, in the order they were asked for. Not one thread per module:
// glibc holds its TLS lock for the whole of a dlopen(), and pthread_create() needs it, so a
// second loader thread started while the first is inside dlopen() kept the bake's thread
// waiting in pthread_create() for the whole image-module load (0.18 s of the Cornell box's
// 0.8 s, in about half the runs: gdb showed the bake's thread there, in preloadGl()).
class Loader {
 public:
  void enqueue(RuntimeModule::State* s) {
    std::lock_guard lock(mutex_);
    if (s->started) return;
    s->started = true;
    queue_.push_back(s);
    if (!thread_.joinable()) thread_ = std::thread([this] { run(); });
    wake_.notify_all();
  }
  // Until s is loaded; at once when it was never asked for.
  void wait(RuntimeModule::State* s) {
    std::unique_lock lock(mutex_);
    wake_.wait(lock, [&] { return !s->started || s->done; });
  }

 private:
  void run() {
    for (;;) {
      RuntimeModule::State* s = nullptr;
      {
        std::unique_lock lock(mutex_);
        wake_.wait(lock, [&] { return !queue_.empty(); });
        s = queue_.front();
        queue_.pop_front();
      }
      s->load();
      {
        std::lock_guard lock(mutex_);
        s->done = true;
      }
      wake_.notify_all();
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<RuntimeModule::State*> queue_;
  std::thread thread_;
};

// Never destroyed: the modules are statics whose destructors wait for their loads at exit, after
// any static Loader would have gone.
Loader& loader() {
  static Loader* l = new Loader;
  return *l;
}

}  // namespace

RuntimeModule::RuntimeModule(std::string file, bool global) : state_(std::make_unique<State>()) {
  state_->file = std::move(file);
  state_->global = global;
}

RuntimeModule::~RuntimeModule() { loader().wait(state_.get()); }

void RuntimeModule::preload() { loader().enqueue(state_.get()); }

void* RuntimeModule::symbol(const char* name) {
  preload();
  loader().wait(state_.get());
  if (!state_->handle) throw ComputeError(state_->path, "could not be loaded: " + state_->error);
  void* f = dlsym(state_->handle, name);
  if (!f) throw ComputeError(state_->path, std::string("has no symbol ") + name);
  return f;
}

}  // namespace baker
