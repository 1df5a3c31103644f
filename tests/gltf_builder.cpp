// Test glTF writer (see gltf_builder.h).
#include "gltf_builder.h"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <stdexcept>

namespace baker::test {
namespace {

std::string base64(const std::vector<uint8_t>& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    uint32_t v = (in[i] << 16) | (in[i + 1] << 8) | in[i + 2];
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += t[(v >> 6) & 63];
    out += t[v & 63];
  }
  if (i + 1 == in.size()) {
    uint32_t v = in[i] << 16;
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += "==";
  } else if (i + 2 == in.size()) {
    uint32_t v = (in[i] << 16) | (in[i + 1] << 8);
    out += t[v >> 18];
    out += t[(v >> 12) & 63];
    out += t[(v >> 6) & 63];
    out += '=';
  }
  return out;
}

}  // namespace

int GltfBuilder::addView(const void* data, size_t bytes) {
  while (bin_.size() % 4) bin_.push_back(0);
  size_t offset = bin_.size();
  bin_.resize(offset + bytes);
  std::memcpy(bin_.data() + offset, data, bytes);
  views_.push_back({{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes}});
  return int(views_.size()) - 1;
}

int GltfBuilder::addAccessor(int view, int componentType, size_t count, const std::string& type) {
  accessors_.push_back(
      {{"bufferView", view}, {"componentType", componentType}, {"count", count}, {"type", type}});
  return int(accessors_.size()) - 1;
}

int GltfBuilder::addMaterial(const MaterialSpec& m) {
  nlohmann::json j = {{"name", m.name},
                      {"pbrMetallicRoughness",
                       {{"baseColorFactor", {m.baseColor.r, m.baseColor.g, m.baseColor.b, 1.0}},
                        {"metallicFactor", 0.0}}},
                      {"emissiveFactor", {m.emissive.r, m.emissive.g, m.emissive.b}},
                      {"doubleSided", m.doubleSided}};
  if (m.emissiveStrength != 1.0)
    j["extensions"]["KHR_materials_emissive_strength"]["emissiveStrength"] = m.emissiveStrength;
  if (m.baseColorTexture >= 0)
    j["pbrMetallicRoughness"]["baseColorTexture"] = {{"index", m.baseColorTexture}};
  materials_.push_back(j);
  return int(materials_.size()) - 1;
}

int GltfBuilder::addImage(const std::string& uri) {
  images_.push_back({{"uri", uri}});
  textures_.push_back({{"source", int(images_.size()) - 1}});
  return int(textures_.size()) - 1;
}

void GltfBuilder::addPointLight(const std::string& name, glm::dvec3 p, double intensity,
                                glm::dvec3 color) {
  lights_.push_back({{"name", name},
                     {"type", "point"},
                     {"intensity", intensity},
                     {"color", {color.r, color.g, color.b}}});
  nodes_.push_back(
      {{"name", name},
       {"translation", {p.x, p.y, p.z}},
       {"extensions", {{"KHR_lights_punctual", {{"light", int(lights_.size()) - 1}}}}}});
}

int GltfBuilder::addMesh(const MeshSpec& m) {
  int pv = addView(m.positions.data(), m.positions.size() * sizeof(glm::vec3));
  int pa = addAccessor(pv, 5126, m.positions.size(), "VEC3");
  glm::vec3 lo(1e30f), hi(-1e30f);
  for (auto& p : m.positions) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  accessors_[pa]["min"] = {lo.x, lo.y, lo.z};
  accessors_[pa]["max"] = {hi.x, hi.y, hi.z};
  nlohmann::json prim = {{"attributes", {{"POSITION", pa}}}, {"mode", m.mode}};
  if (!m.uv0.empty()) {
    int uv = addView(m.uv0.data(), m.uv0.size() * sizeof(glm::vec2));
    prim["attributes"]["TEXCOORD_0"] = addAccessor(uv, 5126, m.uv0.size(), "VEC2");
  }
  if (!m.indices.empty()) {
    std::vector<uint8_t> raw;
    for (uint32_t i : m.indices) {
      if (m.indexComponentType == 5121)
        raw.push_back(uint8_t(i));
      else if (m.indexComponentType == 5123) {
        uint16_t v = uint16_t(i);
        raw.insert(raw.end(), (uint8_t*)&v, (uint8_t*)&v + 2);
      } else
        raw.insert(raw.end(), (const uint8_t*)&i, (const uint8_t*)&i + 4);
    }
    int iv = addView(raw.data(), raw.size());
    prim["indices"] = addAccessor(iv, m.indexComponentType, m.indices.size(), "SCALAR");
  }
  if (m.material >= 0) prim["material"] = m.material;
  meshes_.push_back({{"name", m.name}, {"primitives", {prim}}});
  nlohmann::json node = {{"name", m.name}, {"mesh", int(meshes_.size()) - 1}};
  if (!m.matrix.empty()) node["matrix"] = m.matrix;
  if (!m.translation.empty()) node["translation"] = m.translation;
  if (!m.rotation.empty()) node["rotation"] = m.rotation;
  if (!m.scale.empty()) node["scale"] = m.scale;
  nodes_.push_back(node);
  return int(nodes_.size()) - 1;
}

nlohmann::json GltfBuilder::json(bool externalBuffer, const std::string& bufferUri) const {
  nlohmann::json nodes = nodes_;
  for (const auto& n : extraNodes) nodes.push_back(n);
  std::vector<int> roots;
  for (size_t i = 0; i < nodes.size(); ++i) roots.push_back(int(i));
  nlohmann::json j = {{"asset", {{"version", "2.0"}}},
                      {"scene", 0},
                      {"scenes", {{{"nodes", roots}}}},
                      {"nodes", nodes},
                      {"meshes", meshes_},
                      {"accessors", accessors_},
                      {"bufferViews", views_}};
  if (!materials_.empty()) j["materials"] = materials_;
  if (!images_.empty()) {
    j["images"] = images_;
    j["textures"] = textures_;
  }
  if (!lights_.empty()) {
    j["extensions"]["KHR_lights_punctual"]["lights"] = lights_;
    j["extensionsUsed"] = {"KHR_lights_punctual"};
  }
  if (!extensionsRequired.empty()) j["extensionsRequired"] = extensionsRequired;
  nlohmann::json buffer = {{"byteLength", bin_.size()}};
  if (externalBuffer)
    buffer["uri"] = bufferUri;
  else if (!bufferUri.empty() || true) {
    if (bufferUri != "<glb>")
      buffer["uri"] = "data:application/octet-stream;base64," + base64(bin_);
  }
  j["buffers"] = {buffer};
  return j;
}

void GltfBuilder::write(const std::string& path) const {
  if (path.size() > 4 && path.substr(path.size() - 4) == ".glb") {
    std::string js = json(false, "<glb>").dump();
    while (js.size() % 4) js += ' ';
    std::vector<uint8_t> bin = bin_;
    while (bin.size() % 4) bin.push_back(0);
    std::vector<uint8_t> out;
    auto u32 = [&](uint32_t v) { out.insert(out.end(), (uint8_t*)&v, (uint8_t*)&v + 4); };
    u32(0x46546C67);
    u32(2);
    u32(uint32_t(12 + 8 + js.size() + 8 + bin.size()));
    u32(uint32_t(js.size()));
    u32(0x4E4F534A);
    out.insert(out.end(), js.begin(), js.end());
    u32(uint32_t(bin.size()));
    u32(0x004E4942);
    out.insert(out.end(), bin.begin(), bin.end());
    writeFile(path, out);
  } else {
    writeFile(path, json().dump(1));
  }
}

MeshSpec quadXY(const std::string& name, glm::vec2 lo, glm::vec2 hi, float z, bool flip,
                int material) {
  MeshSpec m;
  m.name = name;
  m.positions = {{lo.x, lo.y, z}, {hi.x, lo.y, z}, {hi.x, hi.y, z}, {lo.x, hi.y, z}};
  m.indices =
      flip ? std::vector<uint32_t>{0, 2, 1, 0, 3, 2} : std::vector<uint32_t>{0, 1, 2, 0, 2, 3};
  m.material = material;
  return m;
}

MeshSpec roomBox(const std::string& name, glm::vec3 lo, glm::vec3 hi, int material) {
  MeshSpec m;
  m.name = name;
  for (int i = 0; i < 8; ++i)
    m.positions.push_back({(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z});
  // Faces pointing inward: each quad listed CCW as seen from inside.
  const uint32_t q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                            {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (auto& f : q) {
    // Listed CCW from outside; reverse for inward.
    m.indices.insert(m.indices.end(), {f[0], f[2], f[1], f[0], f[3], f[2]});
  }
  m.material = material;
  return m;
}

MeshSpec solidBox(const std::string& name, glm::vec3 lo, glm::vec3 hi, int material) {
  MeshSpec m = roomBox(name, lo, hi, material);
  for (size_t t = 0; t < m.indices.size(); t += 3) std::swap(m.indices[t + 1], m.indices[t + 2]);
  return m;
}

MeshSpec voxelRooms(const std::string& name, const std::vector<glm::ivec3>& cells, float cell,
                    int material) {
  MeshSpec m;
  m.name = name;
  m.material = material;
  auto listed = [&](glm::ivec3 c) {
    return std::find(cells.begin(), cells.end(), c) != cells.end();
  };
  for (const glm::ivec3& c : cells)
    for (int axis = 0; axis < 3; ++axis)
      for (int side : {-1, 1}) {
        glm::ivec3 n = c;
        n[axis] += side;
        if (listed(n)) continue;
        // The face's plane and its two in-plane axes; the quad faces -side along `axis` (into c).
        const int a = (axis + 1) % 3, b = (axis + 2) % 3;
        glm::vec3 corner[4];
        for (int k = 0; k < 4; ++k) {
          glm::vec3 x(c);
          x[axis] += side > 0 ? 1.0f : 0.0f;
          x[a] += (k == 1 || k == 2) ? 1.0f : 0.0f;
          x[b] += (k >= 2) ? 1.0f : 0.0f;
          corner[k] = x * cell;
        }
        // (a, b) is right-handed about +axis: counter-clockwise seen from +axis. Facing -axis
        // (side > 0) keeps CCW from inside by reversing.
        const uint32_t base = uint32_t(m.positions.size());
        m.positions.insert(m.positions.end(), corner, corner + 4);
        if (side > 0)
          m.indices.insert(m.indices.end(), {base, base + 2, base + 1, base, base + 3, base + 2});
        else
          m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
      }
  return m;
}

// mkdtemp makes a directory that did not exist before, so no test ever sees another run's
// files (naming by PID did: CI's containers reuse PIDs across the Release and sanitizer runs,
// and a bake test found a stale scene.gltf in "its" directory). Removed when the test program
// exits unless BAKER_KEEP_TEST_FILES is set, for looking at what a test wrote.
std::string tempDir() {
  struct Created {
    std::mutex mutex;
    std::vector<std::filesystem::path> dirs;
    ~Created() {
      if (std::getenv("BAKER_KEEP_TEST_FILES")) return;
      std::error_code ec;
      for (auto& d : dirs) std::filesystem::remove_all(d, ec);
    }
  };
  static Created created;
  std::string pattern = (std::filesystem::temp_directory_path() / "baker_test_XXXXXX").string();
  if (!mkdtemp(pattern.data()))
    throw std::runtime_error("mkdtemp " + pattern + ": " + std::strerror(errno));
  std::lock_guard<std::mutex> lock(created.mutex);
  created.dirs.emplace_back(pattern);
  return pattern;
}

std::vector<uint8_t> readFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void writeFile(const std::string& path, const std::vector<uint8_t>& bytes) {
  std::ofstream(path, std::ios::binary)
      .write((const char*)bytes.data(), std::streamsize(bytes.size()));
}
void writeFile(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary) << text;
}

}  // namespace baker::test
