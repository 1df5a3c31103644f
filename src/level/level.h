// A level as baker sees it after loading: world-space triangles with their node and material,
// materials in SPEC.md's terms (reflectance, exitance), textures decoded to linear float,
// punctual lights and cameras. Plain data; later stages never look at glTF again.
#pragma once
#include <cstdint>
#include <glm/glm.hpp>
#include <limits>
#include <string>
#include <vector>

namespace baker {

using NodeId = uint32_t;
using MaterialId = uint32_t;
using TextureId = uint32_t;
using TriangleId = uint32_t;
inline constexpr uint32_t kInvalidId = ~0u;

struct Node {
  std::string name;  // glTF name, or node_<index> when unnamed (SPEC.md)
  uint32_t gltfIndex = 0;
  glm::dmat4 world{1.0};
};

enum class Wrap : uint8_t { Repeat, Clamp, Mirror };

// An image decoded to linear RGB floats (sRGB colour textures are linearised on load).
struct Texture {
  std::string name;
  int width = 0, height = 0;
  std::vector<float> rgb;  // width * height * 3, row 0 at the top (glTF UV v = 0)
  Wrap wrapS = Wrap::Repeat, wrapT = Wrap::Repeat;
  bool nearest = false;  // magFilter NEAREST
};

struct TextureRef {
  TextureId texture = kInvalidId;
  uint32_t texCoord = 0;  // which TEXCOORD_n set
};

struct Material {
  std::string name;
  glm::dvec3 reflectance{1.0};  // baseColorFactor rgb, before clamping (SPEC.md)
  TextureRef reflectanceTexture;
  glm::dvec3 emission{0.0};  // emissiveFactor * emissiveStrength: exitance E
  TextureRef emissionTexture;
  bool doubleSided = false;
  bool sky = false;  // a Quake sky texture: a sun's light enters the level only through it
};

enum class LightType : uint8_t { Point, Spot, Directional };

// How a point or spot light falls off with distance d. InverseSquare is glTF's (intensity / d^2,
// radiometric); the others are Quake light entities' "delay" values 0-5 as ericw-tools' light
// defines them, in its light units, with `wait` scaling distance and `angleScale` blending the
// cosine: factor (1 - angleScale) + angleScale cos.
enum class Falloff : uint8_t {
  InverseSquare,
  QuakeLinear,          // delay 0: light - d wait
  QuakeInverse,         // delay 1: light 128 / (d wait)
  QuakeInverseSquare,   // delay 2: light (128 / (d wait))^2
  QuakeInfinite,        // delay 3: light
  QuakeLocalMin,        // delay 4: light (a local minimum light)
  QuakeInverseSquareB,  // delay 5: light (128 / (d wait + 128))^2
};

struct PunctualLight {
  std::string name;
  LightType type = LightType::Point;
  glm::dvec3 color{1.0};
  double intensity = 1.0;  // read radiometrically, no 683 lm/W (SPEC.md)
  double range = 0.0;      // 0 = infinite
  double innerCone = 0.0, outerCone = 0.7853981633974483;
  glm::dvec3 position{0.0};
  glm::dvec3 direction{0.0, 0.0, -1.0};  // where it shines (node's -Z)
  NodeId node = kInvalidId;
  Falloff falloff = Falloff::InverseSquare;
  double wait = 1.0, angleScale = 0.5;  // Quake falloffs (and a Quake sun's angle factor)
  // A Quake sun (worldspawn _sunlight, or a light with _sun 1): directional, no falloff, the
  // angle factor above, and it lights a point only where the first surface toward it is sky.
  bool throughSky = false;
  // A Quake light's `style` (0: static; 1-63 animated or switchable). Baked at its nominal
  // brightness like any light; ericw-tools keeps styles apart in their own lightmaps, so a
  // comparison with its style-0 lightmap leaves these out.
  int style = 0;
};

struct Camera {
  std::string name;
  bool perspective = true;
  double yfov = 0.8, aspect = 0.0, znear = 0.01, zfar = 0.0;  // aspect 0: from the image
  double xmag = 1.0, ymag = 1.0;                              // orthographic
  glm::dvec3 position{0.0}, forward{0.0, 0.0, -1.0}, up{0.0, 1.0, 0.0};
  NodeId node = kInvalidId;
};

struct LoadStats {
  uint64_t primitives = 0;
  uint64_t skippedPointPrimitives = 0;
  uint64_t skippedLinePrimitives = 0;
  uint64_t degenerateTriangles = 0;  // dropped
  uint64_t flippedNodes = 0;         // nodes with negative-determinant transforms
  // Quake .map levels (0 otherwise): entities, light entities, brushes (all; skipped: clip,
  // trigger and other never-drawn volumes; liquid: not solid, not baked), faces after CSG.
  uint64_t mapEntities = 0, mapLightEntities = 0, mapBrushes = 0, mapSkippedBrushes = 0,
           mapLiquidBrushes = 0, mapFaces = 0;
  uint64_t mapOutsideTriangles = 0;  // removed by the outside fill (only the void saw them)
};

// A convex solid (a Quake brush): inside where dot(n, x) <= d for every plane (n, d), n unit.
struct ConvexVolume {
  std::vector<glm::dvec4> planes;
  glm::dvec3 lo{0.0}, hi{0.0};  // bounds of its corners
  bool contains(const glm::dvec3& p) const {
    if (p.x < lo.x || p.y < lo.y || p.z < lo.z || p.x > hi.x || p.y > hi.y || p.z > hi.z)
      return false;
    for (const glm::dvec4& q : planes)
      if (glm::dot(glm::dvec3(q), p) > q.w) return false;
    return true;
  }
};

struct Level {
  std::string path;
  std::vector<Node> nodes;  // only nodes that are instanced in the scene
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<PunctualLight> lights;
  std::vector<Camera> cameras;

  // Triangles, three corners each, in world space, counter-clockwise from the front.
  std::vector<glm::dvec3> cornerPosition;  // 3 per triangle
  std::vector<glm::dvec2> cornerUV[2];     // TEXCOORD_0 and _1, 3 per triangle (0 if absent)
  std::vector<NodeId> triangleNode;
  std::vector<MaterialId> triangleMaterial;

  // Largest rounding noise of a float position after its node transform (level units).
  double positionNoise = 0.0;
  glm::dvec3 boundsMin{0.0}, boundsMax{0.0};
  LoadStats stats;
  std::vector<std::string> warnings;
  // Where the level says what is solid (a Quake map's solid brushes, world and brush entities):
  // the seal flood labels cells by it instead of by the faces' orientation. Empty for glTF.
  std::vector<ConvexVolume> solids;
  bool isQuakeMap = false;
  // What one level unit is: 1 m for glTF (its spec's unit); a Quake unit for a .map, taken as
  // 1 inch (0.0254 m, the usual reading of Quake's scale). baked.glb is scaled to metres by it.
  double metresPerUnit = 1.0;
  std::string unitName = "metre";  // from a .map: z-up Quake units turned y up; faces facing the
                                   // void are removed by the seal flood (bspray/seal.h fillOutside)

  size_t triangleCount() const { return triangleNode.size(); }
  // boundsMin / boundsMax from the corners (infinite and inverted when there are none).
  void updateBounds() {
    boundsMin = glm::dvec3(std::numeric_limits<double>::infinity());
    boundsMax = -boundsMin;
    for (const glm::dvec3& p : cornerPosition) {
      boundsMin = glm::min(boundsMin, p);
      boundsMax = glm::max(boundsMax, p);
    }
  }
  double size() const { return glm::length(boundsMax - boundsMin); }  // L in numeric.h
};

// Reads a .gltf or .glb (or a Quake .map: level/quake_map.h). Throws InputError naming the file and
// the element on anything that cannot be used; drops (and counts) degenerate triangles; skips
// points and lines (counted).
// `wads`: for a Quake .map, texture WADs to use instead of its worldspawn "wad" key (--wad).
Level loadLevel(const std::string& path, const std::vector<std::string>& wads = {});
// The same from bytes already in memory (fuzzing, tests). `baseDir` resolves external URIs.
Level loadLevelFromMemory(const std::string& name, const unsigned char* data, size_t size,
                          const std::string& baseDir);

// Bilinear (or nearest) lookup with the texture's wrap modes; uv in glTF convention.
glm::dvec3 sampleTexture(const Texture& texture, glm::dvec2 uv);

}  // namespace baker
