// Writes small glTF files for tests: meshes with chosen index types, modes and node transforms,
// materials, lights. It writes JSON by hand (not through tinygltf) so that tests can also make
// files that are wrong in exactly one way.
#pragma once
#include <array>
#include <cstdint>
#include <glm/glm.hpp>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace baker::test {

struct MeshSpec {
  std::string name;
  std::vector<glm::vec3> positions;
  std::vector<uint32_t> indices;  // empty: non-indexed
  int indexComponentType = 5125;  // 5121 u8, 5123 u16, 5125 u32
  int mode = 4;                   // 4 triangles, 5 strip, 6 fan, 0 points, 1 lines
  int material = -1;
  std::vector<glm::vec2> uv0;
  // Node transform: either a matrix (column-major 16) or TRS.
  std::vector<double> matrix, translation, rotation, scale;
};

struct MaterialSpec {
  std::string name;
  glm::dvec3 baseColor{0.5};
  glm::dvec3 emissive{0.0};
  double emissiveStrength = 1.0;
  bool doubleSided = false;
  int baseColorTexture = -1;  // index into images added with addImage
};

class GltfBuilder {
 public:
  int addMaterial(const MaterialSpec& m);
  int addMesh(const MeshSpec& m);        // one node per mesh, returns node index
  int addImage(const std::string& uri);  // an external image file; returns texture index
  void addPointLight(const std::string& name, glm::dvec3 position, double intensity,
                     glm::dvec3 color = glm::dvec3(1.0));
  nlohmann::json json(bool externalBuffer = false, const std::string& bufferUri = "") const;
  std::vector<uint8_t> bin() const { return bin_; }
  // Writes .gltf (embedded base64 buffer) or, if path ends in .glb, a binary glTF.
  void write(const std::string& path) const;

  std::vector<nlohmann::json> extraNodes;  // appended as-is
  std::vector<std::string> extensionsRequired;

 private:
  int addView(const void* data, size_t bytes);
  int addAccessor(int view, int componentType, size_t count, const std::string& type);
  nlohmann::json materials_ = nlohmann::json::array(), meshes_ = nlohmann::json::array(),
                 nodes_ = nlohmann::json::array(), accessors_ = nlohmann::json::array(),
                 views_ = nlohmann::json::array(), images_ = nlohmann::json::array(),
                 textures_ = nlohmann::json::array(), lights_ = nlohmann::json::array();
  std::vector<uint8_t> bin_;
};

// Geometry helpers (all CCW from the outside / from +normal).
// An axis-aligned quad in z = z0 facing +z (or -z when flip), as two triangles.
MeshSpec quadXY(const std::string& name, glm::vec2 lo, glm::vec2 hi, float z, bool flip,
                int material);
// A closed axis-aligned box with faces pointing inward (a room), 12 triangles.
MeshSpec roomBox(const std::string& name, glm::vec3 lo, glm::vec3 hi, int material);
// The same box with faces pointing outward (a closed solid: a block, a lamp).
MeshSpec solidBox(const std::string& name, glm::vec3 lo, glm::vec3 hi, int material);
// Rooms made of unit cells: every face between a listed cell and an unlisted one becomes an
// inward quad (facing into the listed cell), scaled by `cell`. Cells that touch face to face are
// one room (a doorway where a single cell joins two rooms), so the mesh is closed and manifold
// as long as no two cells touch only along an edge.
MeshSpec voxelRooms(const std::string& name, const std::vector<glm::ivec3>& cells, float cell,
                    int material);
// A temporary directory unique to the test, removed at exit.
std::string tempDir();
std::vector<uint8_t> readFile(const std::string& path);
void writeFile(const std::string& path, const std::vector<uint8_t>& bytes);
void writeFile(const std::string& path, const std::string& text);

}  // namespace baker::test
