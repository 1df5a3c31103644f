// Lightmap files: atlas pages as EXR (linear float H, what an engine multiplies by albedo) and
// PNG (tone-mapped, sRGB-encoded: IEC 61966-2-1), written with OpenImageIO through the module
// libbaker_image_io.so (common/module.h says why); the baked .glb written with tinygltf. The .glb
// shows B = E + rho H through KHR_materials_unlit, the glTF extension made for baked lighting ("a
// material that is not affected by lights"), with the B atlas as base colour on TEXCOORD_1, so any
// viewer shows the bake as baked; viewers without the extension fall back to lit base colour, which
// still shows the light pattern.
#include <fmt/format.h>
#include <tiny_gltf.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <glm/gtc/quaternion.hpp>
#include <map>
#include <sstream>
#include <tuple>

#include "common/atomic_file.h"
#include "common/colour.h"
#include "common/error.h"
#include "common/module.h"
#include "common/parallel.h"
#include "lightmap/image_io_module.h"
#include "lightmap/lightmap.h"

namespace baker {
namespace {

namespace fs = std::filesystem;

// Exposure, clamp to [0, 1], sRGB encode, 8 bits. By table: 8-bit sRGB codes are 256 intervals
// of linear value, so each output is the code whose interval holds the value (its threshold
// is the linear value halfway between two codes' encodings, found once per call).
std::vector<uint8_t> toneMap(const std::vector<float>& rgb, double exposure) {
  double threshold[256];
  for (int c = 0; c < 255; ++c) {
    // Linear value whose encoding is (c + 0.5) / 255: the rounding boundary between c and c+1.
    const double e = (c + 0.5) / 255.0;
    threshold[c] = srgbToLinear(e);
  }
  threshold[255] = INFINITY;
  std::vector<uint8_t> out(rgb.size());
  for (size_t i = 0; i < rgb.size(); ++i) {
    const double v = exposure * double(rgb[i]);
    out[i] = uint8_t(std::lower_bound(threshold, threshold + 255, v) - threshold);
  }
  return out;
}

RuntimeModule& imageIoModule() {
  static RuntimeModule module(kBakerImageIoModule);
  return module;
}

void writeImage(const std::string& path, int w, int h, const void* pixels, bool isFloat) {
  const auto write =
      reinterpret_cast<BakerWriteImageFn>(imageIoModule().symbol(kBakerWriteImageSymbol));
  writeFileAtomicVia(path, [&](const std::string& tmp) {
    char error[512] = "";
    if (write(tmp.c_str(), w, h, pixels, isFloat ? 1 : 0, error, sizeof error) != 0)
      throw ComputeError(path, error);
  });
}

std::string readBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (!in) throw ComputeError(path, "could not be read back");
  return ss.str();
}

// Appends bytes to buffer 0 (4-byte aligned) and returns the new bufferView's index.
int addView(tinygltf::Model& m, const void* data, size_t bytes, int target) {
  std::vector<unsigned char>& buf = m.buffers[0].data;
  while (buf.size() % 4) buf.push_back(0);
  tinygltf::BufferView v;
  v.buffer = 0;
  v.byteOffset = buf.size();
  v.byteLength = bytes;
  if (target) v.target = target;
  const auto* p = static_cast<const unsigned char*>(data);
  buf.insert(buf.end(), p, p + bytes);
  m.bufferViews.push_back(v);
  return int(m.bufferViews.size() - 1);
}

int addAccessor(tinygltf::Model& m, const std::vector<float>& data, int components, bool minMax) {
  tinygltf::Accessor a;
  a.bufferView = addView(m, data.data(), data.size() * sizeof(float), TINYGLTF_TARGET_ARRAY_BUFFER);
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.count = data.size() / size_t(components);
  a.type = components == 3 ? TINYGLTF_TYPE_VEC3 : TINYGLTF_TYPE_VEC2;
  if (minMax) {  // required for POSITION (glTF 2.0, 3.6.2.4)
    a.minValues.assign(size_t(components), 1e300);
    a.maxValues.assign(size_t(components), -1e300);
    for (size_t i = 0; i < data.size(); ++i) {
      const size_t c = i % size_t(components);
      a.minValues[c] = std::min(a.minValues[c], double(data[i]));
      a.maxValues[c] = std::max(a.maxValues[c], double(data[i]));
    }
  }
  m.accessors.push_back(a);
  return int(m.accessors.size() - 1);
}

struct PrimitiveData {
  std::vector<float> position, normal, uv0, uv1;
};

std::string bakedGlb(const Level& level, const Surfaces& surfaces, const Lightmaps& maps,
                     const std::vector<std::string>& pagePngs,
                     const std::vector<std::string>& exrNames, double exposure) {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "baker";
  m.buffers.resize(1);
  m.extensionsUsed.push_back("KHR_materials_unlit");
  // Positions relative to the level's centre (a node translation puts them back), so float
  // keeps its precision for levels far from the origin.
  const glm::dvec3 centre = 0.5 * (level.boundsMin + level.boundsMax);

  tinygltf::Sampler sampler;
  sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
  sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
  sampler.wrapS = sampler.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
  m.samplers.push_back(sampler);
  for (size_t p = 0; p < pagePngs.size(); ++p) {
    tinygltf::Image img;
    img.name = fmt::format("baked_{}", p);
    img.mimeType = "image/png";
    img.bufferView = addView(m, pagePngs[p].data(), pagePngs[p].size(), 0);
    m.images.push_back(img);
    tinygltf::Texture tex;
    tex.sampler = 0;
    tex.source = int(p);
    m.textures.push_back(tex);
  }

  // One primitive per (node, material, page); the material per (material, page).
  std::map<std::tuple<NodeId, MaterialId, uint32_t>, PrimitiveData> prims;
  for (SurfaceId sid = 0; sid < surfaces.surfaces.size(); ++sid) {
    const Surface& s = surfaces.surfaces[sid];
    const SurfaceLightmap& lm = maps.surfaces[sid];
    PrimitiveData& d = prims[{s.node, s.material, lm.page}];
    for (uint32_t t = s.firstTriangle; t < s.firstTriangle + s.triangleCount; ++t)
      for (int k = 0; k < 3; ++k) {
        const glm::dvec3 x = surfaces.corner(level, t, k) - centre;
        const glm::dvec2 q = s.toPlane(surfaces.corner(level, t, k));
        const glm::dvec2 uv0 = surfaces.cornerUV(level, t, k, 0);
        const glm::dvec2 uv1 = atlasUV(maps, sid, q);
        d.position.insert(d.position.end(), {float(x.x), float(x.y), float(x.z)});
        d.normal.insert(d.normal.end(), {float(s.normal.x), float(s.normal.y), float(s.normal.z)});
        d.uv0.insert(d.uv0.end(), {float(uv0.x), float(uv0.y)});
        d.uv1.insert(d.uv1.end(), {float(uv1.x), float(uv1.y)});
      }
  }
  std::map<std::pair<MaterialId, uint32_t>, int> materialOf;
  std::map<NodeId, int> meshOf;
  for (const auto& [key, d] : prims) {
    const auto [node, material, page] = key;
    auto mat = materialOf.find({material, page});
    if (mat == materialOf.end()) {
      tinygltf::Material gm;
      gm.name = level.materials[material].name;
      gm.pbrMetallicRoughness.baseColorTexture.index = int(page);
      gm.pbrMetallicRoughness.baseColorTexture.texCoord = 1;
      gm.pbrMetallicRoughness.metallicFactor = 0.0;
      gm.pbrMetallicRoughness.roughnessFactor = 1.0;
      gm.extensions["KHR_materials_unlit"] = tinygltf::Value(tinygltf::Value::Object());
      m.materials.push_back(gm);
      mat = materialOf.emplace(std::make_pair(material, page), int(m.materials.size() - 1)).first;
    }
    auto mesh = meshOf.find(node);
    if (mesh == meshOf.end()) {
      tinygltf::Mesh gm;
      gm.name = level.nodes[node].name;
      m.meshes.push_back(gm);
      mesh = meshOf.emplace(node, int(m.meshes.size() - 1)).first;
    }
    tinygltf::Primitive prim;
    prim.mode = TINYGLTF_MODE_TRIANGLES;
    prim.material = mat->second;
    prim.attributes["POSITION"] = addAccessor(m, d.position, 3, true);
    prim.attributes["NORMAL"] = addAccessor(m, d.normal, 3, false);
    prim.attributes["TEXCOORD_0"] = addAccessor(m, d.uv0, 2, false);
    prim.attributes["TEXCOORD_1"] = addAccessor(m, d.uv1, 2, false);
    m.meshes[size_t(mesh->second)].primitives.push_back(prim);
  }
  tinygltf::Scene scene;
  scene.name = "baked";
  for (const auto& [node, mesh] : meshOf) {
    tinygltf::Node n;
    n.name = level.nodes[node].name;
    n.mesh = mesh;
    n.translation = {centre.x, centre.y, centre.z};
    m.nodes.push_back(n);
    scene.nodes.push_back(int(m.nodes.size() - 1));
  }
  for (const Camera& c : level.cameras) {
    tinygltf::Camera gc;
    gc.name = c.name;
    if (c.perspective) {
      gc.type = "perspective";
      gc.perspective.yfov = c.yfov;
      gc.perspective.aspectRatio = c.aspect;
      gc.perspective.znear = c.znear;
      gc.perspective.zfar = c.zfar;
    } else {
      gc.type = "orthographic";
      gc.orthographic.xmag = c.xmag;
      gc.orthographic.ymag = c.ymag;
      gc.orthographic.znear = c.znear;
      gc.orthographic.zfar = c.zfar > 0 ? c.zfar : 1e6;
    }
    m.cameras.push_back(gc);
    // glTF cameras look down their local -Z with +Y up.
    const glm::dvec3 z = -glm::normalize(c.forward), x = glm::normalize(glm::cross(c.up, z)),
                     y = glm::cross(z, x);
    const glm::dquat q = glm::quat_cast(glm::dmat3(x, y, z));
    tinygltf::Node n;
    n.name = c.name;
    n.camera = int(m.cameras.size() - 1);
    n.translation = {c.position.x, c.position.y, c.position.z};
    n.rotation = {q.x, q.y, q.z, q.w};
    m.nodes.push_back(n);
    scene.nodes.push_back(int(m.nodes.size() - 1));
  }
  if (level.metresPerUnit != 1.0) {  // one root that scales the level's units to glTF's metres
    tinygltf::Node root;
    root.name = "level_units_to_metres";
    root.scale = {level.metresPerUnit, level.metresPerUnit, level.metresPerUnit};
    root.children = scene.nodes;
    m.nodes.push_back(root);
    scene.nodes = {int(m.nodes.size() - 1)};
  }
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  tinygltf::Value::Array exr;
  for (const std::string& e : exrNames) exr.push_back(tinygltf::Value(e));
  tinygltf::Value::Object bakerInfo{
      {"irradiance_atlas", tinygltf::Value(exr)},
      {"irradiance_texcoord", tinygltf::Value(1)},
      {"irradiance_units", tinygltf::Value(std::string(
                               "linear irradiance H per channel (SPEC.md); B = E + albedo * H"))},
      {"base_color", tinygltf::Value(std::string("B = E + rho H, sRGB, times the exposure"))},
      {"exposure", tinygltf::Value(exposure)},
      {"texel_size", tinygltf::Value(maps.texelSize)},
      {"level_unit", tinygltf::Value(level.unitName)},
      {"metres_per_level_unit", tinygltf::Value(level.metresPerUnit)}};
  m.asset.extras = tinygltf::Value(tinygltf::Value::Object{{"baker", tinygltf::Value(bakerInfo)}});

  tinygltf::TinyGLTF writer;
  std::ostringstream os;
  if (!writer.WriteGltfSceneToStream(&m, os, false, true))
    throw ComputeError("baked.glb", "tinygltf could not serialise the baked level");
  return os.str();
}

std::string safeName(const std::string& s) {
  std::string out;
  for (char c : s)
    out += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return out.empty() ? "node" : out;
}

}  // namespace

WrittenFiles writeLightmapOutputs(const Level& level, const Surfaces& surfaces,
                                  const Patches& patches, const Lightmaps& maps,
                                  const OutputSettings& s) {
  WrittenFiles w;
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) {
    return std::chrono::duration<double>(Clock::now() - t).count();
  };
  const auto tStart = Clock::now();
  auto t0 = tStart;
  w.exposure = s.exposure > 0.0 ? s.exposure : autoExposure(maps, patches, surfaces);
  const fs::path dir(s.outDir);
  makeDirectories(s.outDir);
  const int size = maps.atlasSize;
  std::vector<std::string> pngBytes(maps.pages), exrNames;
  std::vector<std::vector<uint8_t>> bakedPages;
  for (uint32_t p = 0; p < maps.pages; ++p) {
    bakedPages.push_back(toneMap(atlasPage(maps, p, true), w.exposure));
    exrNames.push_back(fmt::format("lightmap_{}.exr", p));
    w.files.insert(w.files.end(), {exrNames.back(), fmt::format("lightmap_{}.png", p),
                                   fmt::format("baked_{}.png", p)});
  }
  // The preview (OSMesa, mostly waiting on llvmpipe's start-up) runs beside the page writers.
  int height = s.previewHeight;  // the camera's aspect ratio when it states one
  if (!level.cameras.empty() && level.cameras[0].perspective && level.cameras[0].aspect > 0.0)
    height = std::max(1, int(std::lround(s.previewWidth / level.cameras[0].aspect)));
  std::vector<uint8_t> preview;
  parallelFor(
      maps.pages + 1, 0,
      [&](size_t task, unsigned) {
        const auto t = Clock::now();
        if (task == maps.pages) {
          w.previewView =
              renderPreview(level, surfaces, maps, bakedPages, s.previewWidth, height, &preview);
          writeImage((dir / "preview.png").string(), s.previewWidth, height, preview.data(), false);
          w.previewSeconds = since(t);
          return;
        }
        const uint32_t p = uint32_t(task);
        const std::vector<float> H = atlasPage(maps, p, false);
        const int h = maps.pageHeight[p];
        writeImage((dir / exrNames[p]).string(), size, h, H.data(), true);
        const std::vector<uint8_t> h8 = toneMap(H, w.exposure);
        writeImage((dir / fmt::format("lightmap_{}.png", p)).string(), size, h, h8.data(), false);
        const std::string baked = (dir / fmt::format("baked_{}.png", p)).string();
        writeImage(baked, size, h, bakedPages[p].data(), false);
        pngBytes[p] = readBytes(baked);
      },
      {}, 1);
  w.files.push_back("preview.png");
  if (s.perSurface) {
    makeDirectories((dir / "surfaces").string());
    for (SurfaceId sid = 0; sid < surfaces.surfaces.size(); ++sid) {
      const SurfaceLightmap& m = maps.surfaces[sid];
      std::vector<float> H(size_t(m.width) * m.height * 3);
      // Image row 0 at the top: the surface's highest v.
      for (int j = 0; j < m.height; ++j)
        for (int i = 0; i < m.width; ++i)
          for (int c = 0; c < 3; ++c)
            H[(size_t(m.height - 1 - j) * m.width + i) * 3 + c] =
                maps.H[m.firstTexel + size_t(j) * m.width + i][c];
      const std::string stem = fmt::format(
          "surfaces/{}_{}", safeName(level.nodes[surfaces.surfaces[sid].node].name), sid);
      writeImage((dir / (stem + ".exr")).string(), m.width, m.height, H.data(), true);
      const std::vector<uint8_t> h8 = toneMap(H, w.exposure);
      writeImage((dir / (stem + ".png")).string(), m.width, m.height, h8.data(), false);
      w.files.insert(w.files.end(), {stem + ".exr", stem + ".png"});
    }
  }
  t0 = Clock::now();
  writeFileAtomic((dir / "baked.glb").string(),
                  bakedGlb(level, surfaces, maps, pngBytes, exrNames, w.exposure));
  w.files.push_back("baked.glb");
  w.glbSeconds = since(t0);
  w.imageSeconds = since(tStart) - w.glbSeconds;  // wall time of pages and preview together
  return w;
}

// The exposure of tone-mapped images: 0.8 over the 99th percentile of lit non-emitting texels'
// B luminance (Rec. 709 weights).
double autoExposure(const Lightmaps& maps, const Patches& P, const Surfaces& surfaces) {
  std::vector<float> lum;
  for (SurfaceId s = 0; s < surfaces.surfaces.size(); ++s) {
    bool emits = false;
    for (PatchId p = P.surfacePatchOffsets[s]; p < P.surfacePatchOffsets[s + 1] && !emits; ++p)
      emits = P.emission[p] != glm::dvec3(0.0);
    if (emits) continue;
    const SurfaceLightmap& m = maps.surfaces[s];
    for (uint64_t t = m.firstTexel; t < m.firstTexel + uint64_t(m.width) * m.height; ++t)
      if (maps.coverage[t] > 0.0f)
        lum.push_back(0.2126f * maps.B[t].x + 0.7152f * maps.B[t].y + 0.0722f * maps.B[t].z);
  }
  if (lum.empty()) return 1.0;
  const size_t k = std::min(lum.size() - 1, size_t(0.99 * double(lum.size())));
  std::nth_element(lum.begin(), lum.begin() + long(k), lum.end());
  return lum[k] > 0.0f ? 0.8 / lum[k] : 1.0;
}

void preloadImageWriter() { imageIoModule().preload(); }

void writeRgbImage(const std::string& path, int w, int h, const float* rgb) {
  writeImage(path, w, h, rgb, true);
}

}  // namespace baker
