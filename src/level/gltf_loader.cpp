// glTF 2.0 loading (Khronos glTF 2.0 specification, sections 3.5-3.9 for nodes, meshes,
// accessors and materials; KHR_lights_punctual; KHR_materials_emissive_strength).
// tinygltf parses the JSON and the containers; everything it hands back is checked here
// again before use (accessor ranges, index ranges, finite numbers, node graph), because a
// level file is untrusted input and a crash is never an acceptable answer to it.
#include <fmt/format.h>
#include <tiny_gltf.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <glm/gtc/quaternion.hpp>
#include <glm/gtc/type_ptr.hpp>
#include <limits>
#include <set>

#include "common/colour.h"
#include "common/error.h"
#include "common/numeric.h"
#include "level/level.h"
#include "level/quake_map.h"

namespace baker {
namespace {

// Extensions whose meaning baker implements. A file that *requires* anything else cannot be
// read correctly and is rejected; merely *used* unknown extensions are ignored with a warning.
const std::set<std::string> kSupportedRequired = {
    "KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_mesh_quantization"};

struct Loader {
  const tinygltf::Model& model;
  std::string file;
  Level level;
  MaterialId defaultMaterial = kInvalidId;
  std::vector<int> textureMap;  // glTF texture index -> TextureId (-1 not yet loaded)

  [[noreturn]] void fail(const std::string& what) const { throw InputError(file, what); }

  // --- accessors ------------------------------------------------------------------------
  static int componentSize(int type) {
    switch (type) {
      case TINYGLTF_COMPONENT_TYPE_BYTE:
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return 1;
      case TINYGLTF_COMPONENT_TYPE_SHORT:
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
        return 2;
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
      case TINYGLTF_COMPONENT_TYPE_FLOAT:
        return 4;
      default:
        return 0;
    }
  }
  static int componentCount(int type) {
    switch (type) {
      case TINYGLTF_TYPE_SCALAR:
        return 1;
      case TINYGLTF_TYPE_VEC2:
        return 2;
      case TINYGLTF_TYPE_VEC3:
        return 3;
      case TINYGLTF_TYPE_VEC4:
        return 4;
      case TINYGLTF_TYPE_MAT2:
        return 4;
      case TINYGLTF_TYPE_MAT3:
        return 9;
      case TINYGLTF_TYPE_MAT4:
        return 16;
      default:
        return 0;
    }
  }
  static double decode(const unsigned char* p, int type, bool normalized) {
    switch (type) {
      case TINYGLTF_COMPONENT_TYPE_BYTE: {
        int8_t v;
        std::memcpy(&v, p, 1);
        return normalized ? std::max(v / 127.0, -1.0) : v;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        return normalized ? p[0] / 255.0 : p[0];
      case TINYGLTF_COMPONENT_TYPE_SHORT: {
        int16_t v;
        std::memcpy(&v, p, 2);
        return normalized ? std::max(v / 32767.0, -1.0) : v;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t v;
        std::memcpy(&v, p, 2);
        return normalized ? v / 65535.0 : v;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
      default: {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      }
    }
  }

  // Reads `count * components` values from a bufferView region after checking that every byte
  // lies inside the view and the view inside its buffer.
  void readStrided(int viewIndex, size_t byteOffset, size_t count, int compType, int comps,
                   bool normalized, const std::string& what, double* out) const {
    if (viewIndex < 0 || size_t(viewIndex) >= model.bufferViews.size())
      fail(fmt::format("{}: bufferView {} does not exist", what, viewIndex));
    const tinygltf::BufferView& view = model.bufferViews[viewIndex];
    if (view.buffer < 0 || size_t(view.buffer) >= model.buffers.size())
      fail(fmt::format("{}: bufferView {} names buffer {}, which does not exist", what, viewIndex,
                       view.buffer));
    const tinygltf::Buffer& buffer = model.buffers[view.buffer];
    const uint64_t elem = uint64_t(componentSize(compType)) * comps;
    const uint64_t stride = view.byteStride ? view.byteStride : elem;
    if (view.byteStride && (view.byteStride < elem || view.byteStride > 252))
      fail(
          fmt::format("{}: bufferView {} has byteStride {} (elements are {} bytes; glTF allows "
                      "up to 252)",
                      what, viewIndex, view.byteStride, elem));
    if (uint64_t(view.byteOffset) + view.byteLength > buffer.data.size())
      fail(
          fmt::format("{}: bufferView {} covers bytes {}..{} of buffer {}, which has only {} "
                      "(truncated file?)",
                      what, viewIndex, view.byteOffset, uint64_t(view.byteOffset) + view.byteLength,
                      view.buffer, buffer.data.size()));
    if (count == 0) return;
    // Overflow-safe: count is bounded by the view's length before the multiplication.
    if (count > view.byteLength || byteOffset > view.byteLength ||
        byteOffset + (count - 1) * stride + elem > view.byteLength)
      fail(
          fmt::format("{}: {} elements of {} bytes from offset {} run past the end of "
                      "bufferView {} ({} bytes)",
                      what, count, elem, byteOffset, viewIndex, view.byteLength));
    const unsigned char* base = buffer.data.data() + view.byteOffset + byteOffset;
    const int cs = componentSize(compType);
    for (size_t i = 0; i < count; ++i)
      for (int c = 0; c < comps; ++c)
        out[i * comps + c] = decode(base + i * stride + size_t(c) * cs, compType, normalized);
  }

  // The whole accessor as doubles (count * components), sparse substitution applied.
  std::vector<double> readAccessor(int index, const std::string& what, int* componentsOut) const {
    if (index < 0 || size_t(index) >= model.accessors.size())
      fail(fmt::format("{}: accessor {} does not exist", what, index));
    const tinygltf::Accessor& acc = model.accessors[index];
    const std::string where = fmt::format("{} (accessor {})", what, index);
    const int comps = componentCount(acc.type);
    if (comps == 0 || componentSize(acc.componentType) == 0)
      fail(fmt::format("{}: unknown type {} / componentType {}", where, acc.type,
                       acc.componentType));
    if (acc.count > (size_t(1) << 31))
      fail(fmt::format("{}: count {} is beyond any level baker can hold", where, acc.count));
    std::vector<double> values(acc.count * comps, 0.0);
    if (acc.bufferView >= 0)
      readStrided(acc.bufferView, acc.byteOffset, acc.count, acc.componentType, comps,
                  acc.normalized, where, values.data());
    if (acc.sparse.isSparse) {
      const size_t n = size_t(std::max(0, acc.sparse.count));
      if (n > acc.count)
        fail(fmt::format("{}: sparse count {} exceeds count {}", where, n, acc.count));
      std::vector<double> idx(n), val(n * comps);
      const int it = acc.sparse.indices.componentType;
      if (it != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
          it != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
          it != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
        fail(fmt::format("{}: sparse indices have componentType {}", where, it));
      readStrided(acc.sparse.indices.bufferView, acc.sparse.indices.byteOffset, n, it, 1, false,
                  where + " sparse indices", idx.data());
      readStrided(acc.sparse.values.bufferView, acc.sparse.values.byteOffset, n, acc.componentType,
                  comps, acc.normalized, where + " sparse values", val.data());
      for (size_t i = 0; i < n; ++i) {
        if (idx[i] >= double(acc.count))
          fail(fmt::format("{}: sparse index {} is out of range (count {})", where, idx[i],
                           acc.count));
        std::copy_n(&val[i * comps], comps, &values[size_t(idx[i]) * comps]);
      }
    }
    *componentsOut = comps;
    return values;
  }

  // --- materials and textures -------------------------------------------------------------
  static glm::dvec3 vec3(const std::vector<double>& v, glm::dvec3 fallback) {
    return v.size() >= 3 ? glm::dvec3(v[0], v[1], v[2]) : fallback;
  }

  TextureRef textureRef(int textureIndex, int texCoord, const std::string& what) {
    if (textureIndex < 0) return {};
    if (size_t(textureIndex) >= model.textures.size())
      fail(fmt::format("{}: texture {} does not exist", what, textureIndex));
    if (texCoord < 0 || texCoord > 1)
      fail(fmt::format("{}: TEXCOORD_{} is not supported (baker reads sets 0 and 1)", what,
                       texCoord));
    if (textureMap[textureIndex] < 0) {
      const tinygltf::Texture& tex = model.textures[textureIndex];
      if (tex.source < 0 || size_t(tex.source) >= model.images.size())
        fail(
            fmt::format("{}: texture {} has no image (source {})", what, textureIndex, tex.source));
      const tinygltf::Image& img = model.images[tex.source];
      if (img.width <= 0 || img.height <= 0 || img.component < 1 || img.component > 4 ||
          (img.bits != 8 && img.bits != 16) ||
          img.image.size() < size_t(img.width) * img.height * img.component * (img.bits / 8))
        fail(fmt::format("{}: image {} ('{}') could not be decoded", what, tex.source, img.uri));
      Texture out;
      out.name = img.name.empty()
                     ? (img.uri.empty() ? fmt::format("image_{}", tex.source) : img.uri)
                     : img.name;
      out.width = img.width;
      out.height = img.height;
      out.rgb.resize(size_t(img.width) * img.height * 3);
      const size_t texels = size_t(img.width) * img.height;
      const double scale = img.bits == 8 ? 1.0 / 255.0 : 1.0 / 65535.0;
      for (size_t i = 0; i < texels; ++i) {
        for (int c = 0; c < 3; ++c) {
          const int src = img.component >= 3 ? c : 0;  // grey images replicate
          const size_t at = (i * img.component + src) * (img.bits / 8);
          double v = img.bits == 8 ? img.image[at]
                                   : double(uint16_t(img.image[at] | (img.image[at + 1] << 8)));
          // Colour textures (base colour, emissive) are sRGB-encoded per the glTF spec.
          out.rgb[i * 3 + c] = float(srgbToLinear(v * scale));
        }
      }
      if (tex.sampler >= 0 && size_t(tex.sampler) < model.samplers.size()) {
        const tinygltf::Sampler& s = model.samplers[tex.sampler];
        auto wrap = [](int w) {
          return w == TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE     ? Wrap::Clamp
                 : w == TINYGLTF_TEXTURE_WRAP_MIRRORED_REPEAT ? Wrap::Mirror
                                                              : Wrap::Repeat;
        };
        out.wrapS = wrap(s.wrapS);
        out.wrapT = wrap(s.wrapT);
        out.nearest = s.magFilter == TINYGLTF_TEXTURE_FILTER_NEAREST;
      }
      textureMap[textureIndex] = int(level.textures.size());
      level.textures.push_back(std::move(out));
    }
    return {TextureId(textureMap[textureIndex]), uint32_t(texCoord)};
  }

  void checkColor(const glm::dvec3& c, const std::string& what, const std::string& field) const {
    for (int i = 0; i < 3; ++i)
      if (!std::isfinite(c[i]) || c[i] < 0.0 || c[i] > 1.0)
        fail(fmt::format(
            "{}: {} [{}, {}, {}] is outside glTF's range [0, 1]{}", what, field, c.r, c.g, c.b,
            field == "emissiveFactor" ? "; brighter emitters use KHR_materials_emissive_strength"
                                      : ""));
  }

  void loadMaterials() {
    for (size_t i = 0; i < model.materials.size(); ++i) {
      const tinygltf::Material& m = model.materials[i];
      Material out;
      out.name = m.name.empty() ? fmt::format("material_{}", i) : m.name;
      const std::string what = fmt::format("material {} ('{}')", i, out.name);
      out.reflectance = vec3(m.pbrMetallicRoughness.baseColorFactor, glm::dvec3(1.0));
      checkColor(out.reflectance, what, "baseColorFactor");
      out.reflectanceTexture = textureRef(m.pbrMetallicRoughness.baseColorTexture.index,
                                          m.pbrMetallicRoughness.baseColorTexture.texCoord, what);
      glm::dvec3 emissive = vec3(m.emissiveFactor, glm::dvec3(0.0));
      checkColor(emissive, what, "emissiveFactor");
      double strength = 1.0;
      auto ext = m.extensions.find("KHR_materials_emissive_strength");
      if (ext != m.extensions.end() && ext->second.Has("emissiveStrength")) {
        const tinygltf::Value& v = ext->second.Get("emissiveStrength");
        if (!v.IsNumber()) fail(what + ": emissiveStrength is not a number");
        strength = v.GetNumberAsDouble();
        if (!std::isfinite(strength) || strength < 0.0)
          fail(fmt::format("{}: emissiveStrength {} must be finite and non-negative", what,
                           strength));
      }
      out.emission = emissive * strength;
      out.emissionTexture = textureRef(m.emissiveTexture.index, m.emissiveTexture.texCoord, what);
      out.doubleSided = m.doubleSided;
      if (m.extensions.count("KHR_texture_transform") ||
          m.pbrMetallicRoughness.baseColorTexture.extensions.count("KHR_texture_transform"))
        level.warnings.push_back(what + ": KHR_texture_transform is ignored");
      level.materials.push_back(std::move(out));
    }
  }

  MaterialId materialFor(int index, const std::string& what) {
    if (index < 0) {
      if (defaultMaterial == kInvalidId) {
        defaultMaterial = MaterialId(level.materials.size());
        Material m;
        m.name = "default";  // glTF's default material: white, not emissive (SPEC.md)
        level.materials.push_back(m);
      }
      return defaultMaterial;
    }
    if (size_t(index) >= model.materials.size())
      fail(fmt::format("{}: material {} does not exist", what, index));
    return MaterialId(index);
  }

  // --- nodes ---------------------------------------------------------------------------
  glm::dmat4 localMatrix(const tinygltf::Node& n, const std::string& what) const {
    glm::dmat4 m(1.0);
    if (n.matrix.size() == 16) {
      m = glm::make_mat4(n.matrix.data());  // column-major, as glTF stores it
    } else {
      if (!n.matrix.empty()) fail(what + ": matrix must have 16 numbers");
      glm::dvec3 t(0.0), s(1.0);
      glm::dquat r(1.0, 0.0, 0.0, 0.0);
      if (n.translation.size() == 3) t = {n.translation[0], n.translation[1], n.translation[2]};
      if (n.scale.size() == 3) s = {n.scale[0], n.scale[1], n.scale[2]};
      if (n.rotation.size() == 4) {
        r = glm::dquat(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
        double len = glm::length(r);
        if (!(len > 0.0) || !std::isfinite(len))
          fail(what + ": rotation is not a valid quaternion");
        r = r / len;
      }
      m = glm::translate(glm::dmat4(1.0), t) * glm::mat4_cast(r) * glm::scale(glm::dmat4(1.0), s);
    }
    for (int c = 0; c < 4; ++c)
      for (int rr = 0; rr < 4; ++rr)
        if (!std::isfinite(m[c][rr])) fail(what + ": transform has a NaN or infinite entry");
    return m;
  }

  void visit(int index, const glm::dmat4& parent, std::vector<uint8_t>& state) {
    if (index < 0 || size_t(index) >= model.nodes.size())
      fail(fmt::format("node {} does not exist", index));
    if (state[index] == 1) fail(fmt::format("node {} is its own ancestor (a cycle)", index));
    if (state[index] == 2)
      fail(fmt::format("node {} has more than one parent (glTF allows one)", index));
    state[index] = 1;
    const tinygltf::Node& n = model.nodes[index];
    const std::string name = n.name.empty() ? fmt::format("node_{}", index) : n.name;
    const std::string what = fmt::format("node {} ('{}')", index, name);
    const glm::dmat4 world = parent * localMatrix(n, what);
    const NodeId id = NodeId(level.nodes.size());
    level.nodes.push_back({name, uint32_t(index), world});

    if (n.mesh >= 0) {
      if (size_t(n.mesh) >= model.meshes.size())
        fail(fmt::format("{}: mesh {} does not exist", what, n.mesh));
      loadMesh(n.mesh, id, world, what);
    }
    if (n.camera >= 0) {
      if (size_t(n.camera) >= model.cameras.size())
        fail(fmt::format("{}: camera {} does not exist", what, n.camera));
      loadCamera(n.camera, id, world);
    }
    auto ext = n.extensions.find("KHR_lights_punctual");
    if (ext != n.extensions.end() && ext->second.Has("light")) {
      const tinygltf::Value& v = ext->second.Get("light");
      int li = v.IsNumber() ? v.GetNumberAsInt() : -1;
      if (li < 0 || size_t(li) >= model.lights.size())
        fail(fmt::format("{}: KHR_lights_punctual light {} does not exist", what, li));
      loadLight(li, id, world);
    }
    for (int child : n.children) visit(child, world, state);
    state[index] = 2;
  }

  void loadCamera(int index, NodeId node, const glm::dmat4& world) {
    const tinygltf::Camera& c = model.cameras[index];
    Camera out;
    out.name = c.name.empty() ? fmt::format("camera_{}", index) : c.name;
    out.node = node;
    out.perspective = c.type != "orthographic";
    if (out.perspective) {
      out.yfov = c.perspective.yfov;
      out.aspect = c.perspective.aspectRatio;
      out.znear = c.perspective.znear;
      out.zfar = c.perspective.zfar;
    } else {
      out.xmag = c.orthographic.xmag;
      out.ymag = c.orthographic.ymag;
      out.znear = c.orthographic.znear;
      out.zfar = c.orthographic.zfar;
    }
    out.position = glm::dvec3(world * glm::dvec4(0, 0, 0, 1));
    out.forward = glm::normalize(glm::dvec3(world * glm::dvec4(0, 0, -1, 0)));
    out.up = glm::normalize(glm::dvec3(world * glm::dvec4(0, 1, 0, 0)));
    if (!std::isfinite(out.yfov) || out.yfov <= 0.0 || out.yfov >= 3.14159 ||
        !std::isfinite(out.forward.x) || !std::isfinite(out.up.x)) {
      level.warnings.push_back(fmt::format("camera '{}' is degenerate and is ignored", out.name));
      return;
    }
    level.cameras.push_back(out);
  }

  void loadLight(int index, NodeId node, const glm::dmat4& world) {
    const tinygltf::Light& l = model.lights[index];
    PunctualLight out;
    out.name = l.name.empty() ? fmt::format("light_{}", index) : l.name;
    const std::string what = fmt::format("KHR_lights_punctual light {} ('{}')", index, out.name);
    out.node = node;
    if (l.type == "point")
      out.type = LightType::Point;
    else if (l.type == "spot")
      out.type = LightType::Spot;
    else if (l.type == "directional")
      out.type = LightType::Directional;
    else
      fail(fmt::format("{}: unknown type '{}'", what, l.type));
    out.color = vec3(l.color, glm::dvec3(1.0));
    out.intensity = l.intensity;
    out.range = l.range;
    out.innerCone = l.spot.innerConeAngle;
    out.outerCone = l.spot.outerConeAngle;
    for (int c = 0; c < 3; ++c)
      if (!std::isfinite(out.color[c]) || out.color[c] < 0.0)
        fail(what + ": color must be finite and non-negative");
    if (!std::isfinite(out.intensity) || out.intensity < 0.0)
      fail(fmt::format("{}: intensity {} must be finite and non-negative", what, out.intensity));
    if (!std::isfinite(out.range) || out.range < 0.0)
      fail(fmt::format("{}: range {} must be finite and non-negative", what, out.range));
    if (out.type == LightType::Spot &&
        !(out.innerCone >= 0.0 && out.innerCone < out.outerCone && out.outerCone <= 1.5707963268))
      fail(
          fmt::format("{}: spot cone angles inner {} / outer {} must satisfy 0 <= inner < outer "
                      "<= pi/2",
                      what, out.innerCone, out.outerCone));
    out.position = glm::dvec3(world * glm::dvec4(0, 0, 0, 1));
    glm::dvec3 dir = glm::dvec3(world * glm::dvec4(0, 0, -1, 0));
    if (!(glm::length(dir) > 0.0)) fail(what + ": its node's transform has no -Z direction");
    out.direction = glm::normalize(dir);
    level.lights.push_back(out);
  }

  void loadMesh(int meshIndex, NodeId node, const glm::dmat4& world, const std::string& nodeWhat) {
    const tinygltf::Mesh& mesh = model.meshes[meshIndex];
    const glm::dmat3 linear(world);
    const bool flip = glm::determinant(linear) < 0.0;  // mirrored: CCW becomes CW
    if (flip) ++level.stats.flippedNodes;
    double scale = 0.0;
    for (int c = 0; c < 3; ++c) scale = std::max(scale, glm::length(linear[c]));

    for (size_t p = 0; p < mesh.primitives.size(); ++p) {
      const tinygltf::Primitive& prim = mesh.primitives[p];
      const std::string what =
          fmt::format("{}: mesh {} ('{}') primitive {}", nodeWhat, meshIndex, mesh.name, p);
      ++level.stats.primitives;
      switch (prim.mode) {
        case TINYGLTF_MODE_POINTS:
          ++level.stats.skippedPointPrimitives;
          continue;
        case TINYGLTF_MODE_LINE:
        case TINYGLTF_MODE_LINE_LOOP:
        case TINYGLTF_MODE_LINE_STRIP:
          ++level.stats.skippedLinePrimitives;
          continue;
        case TINYGLTF_MODE_TRIANGLES:
        case TINYGLTF_MODE_TRIANGLE_STRIP:
        case TINYGLTF_MODE_TRIANGLE_FAN:
        case -1:
          break;  // tinygltf's "absent" means the default, TRIANGLES
        default:
          fail(fmt::format("{}: unknown mode {}", what, prim.mode));
      }
      const int mode = prim.mode == -1 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
      auto posIt = prim.attributes.find("POSITION");
      if (posIt == prim.attributes.end()) fail(what + ": has no POSITION attribute");
      int comps = 0;
      std::vector<double> pos = readAccessor(posIt->second, what + " POSITION", &comps);
      if (comps != 3) fail(what + ": POSITION must be VEC3");
      const size_t vertexCount = pos.size() / 3;
      for (size_t i = 0; i < pos.size(); ++i)
        if (!std::isfinite(pos[i]))
          fail(fmt::format("{}: POSITION (accessor {}) vertex {} has a NaN or infinite coordinate",
                           what, posIt->second, i / 3));

      std::vector<double> uv[2];
      for (int set = 0; set < 2; ++set) {
        auto it = prim.attributes.find(fmt::format("TEXCOORD_{}", set));
        if (it == prim.attributes.end()) continue;
        int uvComps = 0;
        uv[set] = readAccessor(it->second, fmt::format("{} TEXCOORD_{}", what, set), &uvComps);
        if (uvComps != 2 || uv[set].size() / 2 != vertexCount)
          fail(fmt::format("{}: TEXCOORD_{} must be VEC2 with one entry per vertex", what, set));
        for (double v : uv[set])
          if (!std::isfinite(v)) fail(fmt::format("{}: TEXCOORD_{} has a NaN", what, set));
      }

      std::vector<uint32_t> indices;
      if (prim.indices >= 0) {
        if (size_t(prim.indices) < model.accessors.size()) {
          const int ct = model.accessors[prim.indices].componentType;
          if (ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE &&
              ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT &&
              ct != TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT)
            fail(fmt::format("{}: indices (accessor {}) must be unsigned integers", what,
                             prim.indices));
        }
        int ic = 0;
        std::vector<double> raw = readAccessor(prim.indices, what + " indices", &ic);
        if (ic != 1) fail(what + ": indices must be SCALAR");
        indices.resize(raw.size());
        for (size_t i = 0; i < raw.size(); ++i) {
          if (raw[i] >= double(vertexCount))
            fail(fmt::format("{}: index {} at position {} is out of range ({} vertices)", what,
                             raw[i], i, vertexCount));
          indices[i] = uint32_t(raw[i]);
        }
      } else {
        indices.resize(vertexCount);
        for (size_t i = 0; i < vertexCount; ++i) indices[i] = uint32_t(i);
      }

      const MaterialId material = materialFor(prim.material, what);
      auto emit = [&](uint32_t a, uint32_t b, uint32_t c) {
        if (flip) std::swap(b, c);
        for (uint32_t v : {a, b, c}) {
          const glm::dvec3 local(pos[3 * v], pos[3 * v + 1], pos[3 * v + 2]);
          level.cornerPosition.push_back(glm::dvec3(world * glm::dvec4(local, 1.0)));
          const double mag = std::max({std::abs(local.x), std::abs(local.y), std::abs(local.z)});
          level.positionNoise =
              std::max(level.positionNoise, eps::kFloatPositionNoise * mag * scale);
          for (int set = 0; set < 2; ++set)
            level.cornerUV[set].push_back(
                uv[set].empty() ? glm::dvec2(0.0) : glm::dvec2(uv[set][2 * v], uv[set][2 * v + 1]));
        }
        level.triangleNode.push_back(node);
        level.triangleMaterial.push_back(material);
      };
      const size_t n = indices.size();
      if (mode == TINYGLTF_MODE_TRIANGLES) {
        if (n % 3 != 0)
          level.warnings.push_back(
              fmt::format("{}: {} indices is not a multiple of 3; the last "
                          "{} are ignored",
                          what, n, n % 3));
        for (size_t i = 0; i + 2 < n; i += 3) emit(indices[i], indices[i + 1], indices[i + 2]);
      } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
        // glTF 2.0 3.7.2.1: triangle i is {v_i, v_(i+1+i%2), v_(i+2-i%2)}.
        for (size_t i = 0; i + 2 < n; ++i)
          emit(indices[i], indices[i + 1 + i % 2], indices[i + 2 - i % 2]);
      } else {
        // Fans: triangle i is {v_(i+1), v_(i+2), v_0}.
        for (size_t i = 0; i + 2 < n; ++i) emit(indices[i + 1], indices[i + 2], indices[0]);
      }
    }
  }

  // Drops triangles too small or too thin to have a normal (numeric.h), counting them.
  void dropDegenerate() {
    const size_t count = level.triangleNode.size();
    if (count == 0) return;
    glm::dvec3 lo(std::numeric_limits<double>::infinity()), hi(-lo);
    for (const glm::dvec3& p : level.cornerPosition) {
      lo = glm::min(lo, p);
      hi = glm::max(hi, p);
    }
    const double L = glm::length(hi - lo);
    const double minArea = std::pow(eps::kDegenerateAreaRelative * L, 2);
    size_t out = 0;
    for (size_t t = 0; t < count; ++t) {
      const glm::dvec3 a = level.cornerPosition[3 * t], b = level.cornerPosition[3 * t + 1],
                       c = level.cornerPosition[3 * t + 2];
      const double area = 0.5 * glm::length(glm::cross(b - a, c - a));
      const double longest = std::max({glm::length(b - a), glm::length(c - b), glm::length(a - c)});
      if (!(area > minArea) || area < eps::kNeedleAreaRatio * longest * longest) {
        ++level.stats.degenerateTriangles;
        continue;
      }
      for (int k = 0; k < 3; ++k) {
        level.cornerPosition[3 * out + k] = level.cornerPosition[3 * t + k];
        for (int set = 0; set < 2; ++set)
          level.cornerUV[set][3 * out + k] = level.cornerUV[set][3 * t + k];
      }
      level.triangleNode[out] = level.triangleNode[t];
      level.triangleMaterial[out] = level.triangleMaterial[t];
      ++out;
    }
    level.cornerPosition.resize(3 * out);
    for (auto& uv : level.cornerUV) uv.resize(3 * out);
    level.triangleNode.resize(out);
    level.triangleMaterial.resize(out);
    if (level.stats.degenerateTriangles)
      level.warnings.push_back(fmt::format("dropped {} degenerate (zero-area or needle) triangles",
                                           level.stats.degenerateTriangles));
  }

  void run() {
    for (const std::string& ext : model.extensionsRequired)
      if (!kSupportedRequired.count(ext))
        fail(
            fmt::format("requires extension {}, which baker does not support (supported: "
                        "KHR_lights_punctual, KHR_materials_emissive_strength, "
                        "KHR_mesh_quantization)",
                        ext));
    textureMap.assign(model.textures.size(), -1);
    loadMaterials();

    std::vector<int> roots;
    if (!model.scenes.empty()) {
      const int s = model.defaultScene >= 0 ? model.defaultScene : 0;
      if (size_t(s) >= model.scenes.size()) fail(fmt::format("scene {} does not exist", s));
      roots = model.scenes[s].nodes;
    } else {
      // No scene: every node that is nobody's child is a root.
      std::vector<uint8_t> isChild(model.nodes.size(), 0);
      for (const auto& n : model.nodes)
        for (int c : n.children)
          if (c >= 0 && size_t(c) < isChild.size()) isChild[c] = 1;
      for (size_t i = 0; i < model.nodes.size(); ++i)
        if (!isChild[i]) roots.push_back(int(i));
    }
    std::vector<uint8_t> state(model.nodes.size(), 0);
    for (int r : roots) visit(r, glm::dmat4(1.0), state);

    dropDegenerate();
    if (level.triangleNode.empty())
      fail("contains no triangles (after skipping points, lines and degenerate triangles)");
    level.updateBounds();
    if (!std::isfinite(level.size()))
      fail("world-space positions overflow double precision (absurd node transforms)");
    if (level.stats.skippedPointPrimitives || level.stats.skippedLinePrimitives)
      level.warnings.push_back(fmt::format("skipped {} point and {} line primitives",
                                           level.stats.skippedPointPrimitives,
                                           level.stats.skippedLinePrimitives));
  }
};

std::string trimmed(std::string s) {
  while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
  for (char& c : s)
    if (c == '\n') c = ';';
  return s;
}

}  // namespace

Level loadLevelFromMemory(const std::string& name, const unsigned char* data, size_t size,
                          const std::string& baseDir) {
  tinygltf::TinyGLTF gltf;
  tinygltf::Model model;
  std::string err, warn;
  if (size == 0) throw InputError(name, "is empty");
  const bool binary = size >= 4 && std::memcmp(data, "glTF", 4) == 0;
  bool ok = false;
  try {
    ok = binary ? gltf.LoadBinaryFromMemory(&model, &err, &warn, data, unsigned(size), baseDir)
                : gltf.LoadASCIIFromString(&model, &err, &warn, reinterpret_cast<const char*>(data),
                                           unsigned(size), baseDir);
  } catch (const std::exception& e) {
    // tinygltf lets some nlohmann::json exceptions escape on malformed input.
    throw InputError(name, std::string("is not valid glTF: ") + e.what());
  }
  if (!ok) {
    std::string why = trimmed(err.empty() ? warn : err);
    if (why.empty()) why = "unknown parse failure";
    throw InputError(name,
                     std::string("is not valid ") + (binary ? "GLB" : "glTF JSON") + ": " + why);
  }
  Loader loader{model, name, {}, kInvalidId, {}};
  loader.level.path = name;
  loader.run();
  return std::move(loader.level);
}

Level loadLevel(const std::string& path, const std::vector<std::string>& wads) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) throw InputError(path, "does not exist");
  if (std::filesystem::is_directory(path, ec))
    throw InputError(path, "is a directory, not a level file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path, "cannot be opened for reading");
  std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)),
                                   std::istreambuf_iterator<char>());
  if (in.bad()) throw InputError(path, "could not be read");
  const std::string dir = std::filesystem::path(path).parent_path().string();
  std::string ext = std::filesystem::path(path).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (ext == ".map")
    return loadQuakeMapFromMemory(path, std::string(bytes.begin(), bytes.end()),
                                  dir.empty() ? "." : dir, MapOptions{wads});
  return loadLevelFromMemory(path, bytes.data(), bytes.size(), dir.empty() ? "." : dir);
}

}  // namespace baker
