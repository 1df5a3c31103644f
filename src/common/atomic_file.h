// Writes a file so that no reader ever sees half of it: the bytes go to a temporary file in the
// same directory, which is then renamed over the target (rename is atomic on POSIX).
#pragma once
#include <string>

namespace baker {

// Throws ComputeError naming `path` if the directory is not writable or the disk is full.
void writeFileAtomic(const std::string& path, const std::string& bytes);

}  // namespace baker
