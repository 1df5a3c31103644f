// Writes a file so that no reader ever sees half of it: the bytes go to a temporary file in the
// same directory, which is then renamed over the target (rename is atomic on POSIX).
#pragma once
#include <functional>
#include <string>

namespace baker {

// Throws ComputeError naming `path` if the directory is not writable or the disk is full.
void writeFileAtomic(const std::string& path, const std::string& bytes);

// Creates `dir` and its parents if missing; throws ComputeError naming it when that fails.
void makeDirectories(const std::string& dir);

// For writers that want a file name (image libraries): `write` is called with a temporary path
// in the same directory that keeps `path`'s extension (so format detection still works), and
// the result is renamed over `path`. If `write` throws, the temporary file is removed.
void writeFileAtomicVia(const std::string& path,
                        const std::function<void(const std::string& tmp)>& write);

}  // namespace baker
