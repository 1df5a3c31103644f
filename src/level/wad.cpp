// WAD2 reading and palette colours (wad.h). Every offset and size is checked against the file
// before it is used: a damaged WAD is an InputError, never a read past the end.
#include "level/wad.h"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cstring>
#include <fstream>

#include "common/colour.h"
#include "common/error.h"

namespace baker {
namespace {

std::string readAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot be opened for reading");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

uint32_t u32(const std::string& b, size_t at) {
  uint32_t v = 0;
  std::memcpy(&v, b.data() + at, 4);  // WAD2 is little-endian, as is every target baker builds on
  return v;
}

std::string name16(const std::string& b, size_t at) {
  std::string s(b.data() + at, strnlen(b.data() + at, 16));
  for (char& c : s) c = char(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

}  // namespace

std::vector<WadTexture> readWad2(const std::string& path) {
  const std::string b = readAll(path);
  if (b.size() < 12 || b.compare(0, 4, "WAD2") != 0)
    throw InputError(path, "is not a WAD2 file (no 'WAD2' header)");
  const uint32_t count = u32(b, 4), dir = u32(b, 8);
  if (dir > b.size() || count > (b.size() - dir) / 32)
    throw InputError(path, fmt::format("has a directory of {} lumps at byte {} beyond its {} bytes",
                                       count, dir, b.size()));
  std::vector<WadTexture> out;
  for (uint32_t i = 0; i < count; ++i) {
    const size_t e = dir + 32 * size_t(i);
    const uint32_t pos = u32(b, e), disk = u32(b, e + 4);
    const uint8_t type = uint8_t(b[e + 12]), compression = uint8_t(b[e + 13]);
    const std::string lump = name16(b, e + 16);
    if (type != 0x44) continue;  // only miptex lumps are textures
    if (compression != 0)
      throw InputError(path,
                       fmt::format("lump '{}' is compressed, which WAD2 readers never had", lump));
    if (pos > b.size() || disk > b.size() - pos || disk < 40)
      throw InputError(path, fmt::format("lump '{}' lies outside the file", lump));
    WadTexture t;
    t.name = name16(b, pos);
    if (t.name.empty()) t.name = lump;
    t.width = u32(b, pos + 16);
    t.height = u32(b, pos + 20);
    const uint32_t mip0 = u32(b, pos + 24);
    if (t.width == 0 || t.height == 0 || t.width > 4096 || t.height > 4096 || mip0 > disk ||
        uint64_t(t.width) * t.height > disk - mip0)
      throw InputError(path, fmt::format("texture '{}' ({} x {}) does not fit its lump", t.name,
                                         t.width, t.height));
    t.pixels.assign(b.begin() + long(pos + mip0),
                    b.begin() + long(pos + mip0 + t.width * t.height));
    out.push_back(std::move(t));
  }
  return out;
}

std::vector<glm::dvec3> readPalette(const std::string& path) {
  const std::string b = readAll(path);
  if (b.size() != 768)
    throw InputError(
        path, fmt::format("is {} bytes; a Quake palette is 768 (256 RGB colours)", b.size()));
  std::vector<glm::dvec3> p(256);
  for (int i = 0; i < 256; ++i)
    for (int c = 0; c < 3; ++c)
      p[i][c] = srgbToLinear(double(static_cast<unsigned char>(b[3 * i + c])) / 255.0);
  return p;
}

glm::dvec3 averageColour(const WadTexture& t, const std::vector<glm::dvec3>& palette) {
  glm::dvec3 sum(0.0);
  for (uint8_t i : t.pixels) sum += palette[i];
  return t.pixels.empty() ? sum : sum / double(t.pixels.size());
}

}  // namespace baker
