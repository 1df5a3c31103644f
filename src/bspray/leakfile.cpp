// Leak files (leakfile.h), written with tinygltf.
#include "bspray/leakfile.h"

#include <fmt/format.h>
#include <tiny_gltf.h>

#include <filesystem>
#include <sstream>

#include "common/atomic_file.h"
#include "common/error.h"

namespace baker {

std::string leakPointfile(const LeakPath& leak) {
  std::string s;
  for (const glm::dvec3& p : leak.path) s += fmt::format("{:.9g} {:.9g} {:.9g}\n", p.x, p.y, p.z);
  return s;
}

std::string leakGltf(const LeakPath& leak) {
  tinygltf::Model m;
  m.asset.version = "2.0";
  m.asset.generator = "baker";
  m.extensionsUsed.push_back("KHR_materials_unlit");
  // Positions relative to the path's first point (the node's translation), so float keeps its
  // precision far from the origin.
  const glm::dvec3 origin = leak.path.empty() ? glm::dvec3(0.0) : leak.path.front();
  std::vector<float> xyz;
  for (const glm::dvec3& p : leak.path)
    for (int c = 0; c < 3; ++c) xyz.push_back(float(p[c] - origin[c]));
  m.buffers.resize(1);
  m.buffers[0].data.resize(xyz.size() * sizeof(float));
  std::memcpy(m.buffers[0].data.data(), xyz.data(), m.buffers[0].data.size());
  tinygltf::BufferView view;
  view.buffer = 0;
  view.byteLength = m.buffers[0].data.size();
  view.target = TINYGLTF_TARGET_ARRAY_BUFFER;
  m.bufferViews.push_back(view);
  tinygltf::Accessor a;
  a.bufferView = 0;
  a.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
  a.count = leak.path.size();
  a.type = TINYGLTF_TYPE_VEC3;
  a.minValues.assign(3, 1e300);
  a.maxValues.assign(3, -1e300);
  for (size_t i = 0; i < xyz.size(); ++i) {  // required for POSITION (glTF 2.0, 3.6.2.4)
    a.minValues[i % 3] = std::min(a.minValues[i % 3], double(xyz[i]));
    a.maxValues[i % 3] = std::max(a.maxValues[i % 3], double(xyz[i]));
  }
  m.accessors.push_back(a);
  tinygltf::Material mat;
  mat.name = "leak";
  mat.pbrMetallicRoughness.baseColorFactor = {1.0, 0.0, 0.0, 1.0};
  mat.extensions["KHR_materials_unlit"] = tinygltf::Value(tinygltf::Value::Object());
  m.materials.push_back(mat);
  tinygltf::Primitive prim;
  prim.attributes["POSITION"] = 0;
  prim.material = 0;
  prim.mode = TINYGLTF_MODE_LINE_STRIP;
  tinygltf::Mesh mesh;
  mesh.name = "leak";
  mesh.primitives.push_back(prim);
  m.meshes.push_back(mesh);
  tinygltf::Node node;
  node.name = "leak from " + leak.source;
  node.mesh = 0;
  node.translation = {origin.x, origin.y, origin.z};
  m.nodes.push_back(node);
  tinygltf::Scene scene;
  scene.nodes.push_back(0);
  m.scenes.push_back(scene);
  m.defaultScene = 0;
  tinygltf::TinyGLTF writer;
  std::ostringstream os;
  if (!writer.WriteGltfSceneToStream(&m, os, true, false))
    throw ComputeError("leak.gltf", "tinygltf could not serialise the leak path");
  return os.str();
}

std::vector<std::string> writeLeakFiles(const LeakPath& leak, const std::string& dir) {
  const std::filesystem::path d(dir);
  writeFileAtomic((d / "leak.pts").string(), leakPointfile(leak));
  writeFileAtomic((d / "leak.gltf").string(), leakGltf(leak));
  return {"leak.pts", "leak.gltf"};
}

}  // namespace baker
