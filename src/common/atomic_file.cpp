#include "common/atomic_file.h"

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "common/error.h"

namespace baker {

void writeFileAtomic(const std::string& path, const std::string& bytes) {
  const std::string tmp = path + ".tmp." + std::to_string(getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw ComputeError(path, "cannot be written (is the directory writable?)");
    out.write(bytes.data(), std::streamsize(bytes.size()));
    out.flush();
    if (!out) {
      out.close();
      std::remove(tmp.c_str());
      throw ComputeError(path, "could not be written completely (disk full?)");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw ComputeError(path, "could not be moved into place: " + ec.message());
  }
}

void makeDirectories(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw ComputeError(dir, "cannot create the output directory: " + ec.message());
}

void writeFileAtomicVia(const std::string& path,
                        const std::function<void(const std::string& tmp)>& write) {
  const std::filesystem::path target(path);
  // Built by append: GCC 12 reports a false -Wrestrict on the chain of operator+ here.
  std::string name = ".";
  name.append(target.stem().string())
      .append(".tmp")
      .append(std::to_string(getpid()))
      .append(target.extension().string());
  const std::string tmp = (target.parent_path() / name).string();
  try {
    write(tmp);
  } catch (...) {
    std::remove(tmp.c_str());
    throw;
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::remove(tmp.c_str());
    throw ComputeError(path, "could not be moved into place: " + ec.message());
  }
}

}  // namespace baker
