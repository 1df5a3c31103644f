// WAD2 texture files (Quake's gfx/*.wad): a header "WAD2", a lump count and a directory of
// 32-byte entries (offset, disk size, size, type, compression, name[16]); texture lumps are type
// 0x44, a miptex: name[16], width, height, four mip offsets, then 8-bit palette indices.
//
// The colours are indices into Quake's 256-colour palette (palette.lmp, 768 bytes of sRGB),
// which is game data, not in the WADs: a texture's reflectance is its palette colours averaged
// in linear light when a palette is found, and unknown otherwise.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

namespace baker {

struct WadTexture {
  std::string name;  // lower case
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> pixels;  // mip level 0, palette indices
};

// Throws InputError naming the file on a bad header, directory or lump.
std::vector<WadTexture> readWad2(const std::string& path);

// 256 colours, linear (sRGB decoded). Throws InputError unless the file is 768 bytes.
std::vector<glm::dvec3> readPalette(const std::string& path);

// The mean of the texture's colours in linear light.
glm::dvec3 averageColour(const WadTexture& t, const std::vector<glm::dvec3>& palette);

}  // namespace baker
