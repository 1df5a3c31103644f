// Closed-form form factors (Howell, "A Catalog of Radiation Heat Transfer Configuration
// Factors", 3rd ed.; Siegel & Howell, "Thermal Radiation Heat Transfer") and helpers that make
// the test scenes and reduce patch matrices to node matrices.
#pragma once
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

#include "bspray/occluder.h"
#include "gltf_builder.h"
#include "hemicube/hemicube.h"

namespace baker::test {

// Whether the occluder's answer for the segment a-b changes when the whole segment moves by
// delta along any axis: it grazes an edge or face, where two exact methods may differ.
inline bool grazes(const Occluder& occ, const glm::dvec3& a, const glm::dvec3& b, double delta) {
  const bool here = occ.occluded(a, b);
  for (int axis = 0; axis < 3; ++axis)
    for (double sgn : {-1.0, 1.0}) {
      glm::dvec3 d(0.0);
      d[axis] = sgn * delta;
      if (occ.occluded(a + d, b + d) != here) return true;
    }
  return false;
}

// C-11: directly opposed parallel rectangles a x b at distance c.
inline double ffParallelRectangles(double a, double b, double c) {
  const double X = a / c, Y = b / c, pi = std::numbers::pi;
  const double x1 = std::sqrt(1 + X * X), y1 = std::sqrt(1 + Y * Y);
  return 2.0 / (pi * X * Y) *
         (std::log(x1 * y1 / std::sqrt(1 + X * X + Y * Y)) + X * y1 * std::atan(X / y1) +
          Y * x1 * std::atan(Y / x1) - X * std::atan(X) - Y * std::atan(Y));
}

// C-14: rectangles at 90 degrees sharing an edge of length l; from the w-wide one to the h-tall
// one.
inline double ffPerpendicularRectangles(double l, double w, double h) {
  const double W = w / l, H = h / l, pi = std::numbers::pi;
  const double W2 = W * W, H2 = H * H, S = W2 + H2;
  const double logTerm = std::log((1 + W2) * (1 + H2) / (1 + S)) +
                         W2 * std::log(W2 * (1 + S) / ((1 + W2) * S)) +
                         H2 * std::log(H2 * (1 + S) / ((1 + H2) * S));
  return (W * std::atan(1 / W) + H * std::atan(1 / H) - std::sqrt(S) * std::atan(1 / std::sqrt(S)) +
          0.25 * logTerm) /
         (pi * W);
}

// C-41: coaxial parallel disks, radius r1 to radius r2 at distance h.
inline double ffCoaxialDisks(double r1, double r2, double h) {
  const double R1 = r1 / h, R2 = r2 / h, X = 1 + (1 + R2 * R2) / (R1 * R1);
  return 0.5 * (X - std::sqrt(X * X - 4 * (R2 / R1) * (R2 / R1)));
}

// B-3: differential area to a parallel a x b rectangle at height c, normal through a corner.
inline double ffPointToCornerRectangle(double a, double b, double c) {
  const double A = a / c, B = b / c;
  return (A / std::sqrt(1 + A * A) * std::atan(B / std::sqrt(1 + A * A)) +
          B / std::sqrt(1 + B * B) * std::atan(A / std::sqrt(1 + B * B))) /
         (2 * std::numbers::pi);
}

// Node-level F[I][J] (SPEC.md): area-weighted over I's patches of the sum over J's patches.
inline std::vector<std::vector<double>> nodeMatrix(const Patches& P, const FormFactorMatrix& m,
                                                   size_t nodes) {
  std::vector<std::vector<double>> F(nodes, std::vector<double>(nodes, 0.0));
  std::vector<double> area(nodes, 0.0);
  for (PatchId i = 0; i < P.size(); ++i) {
    area[P.node[i]] += P.area[i];
    for (uint64_t k = m.offsets[i]; k < m.offsets[i + 1]; ++k)
      F[P.node[i]][P.node[m.columns[k]]] += P.area[i] * m.values[k];
  }
  for (size_t I = 0; I < nodes; ++I)
    for (size_t J = 0; J < nodes; ++J)
      if (area[I] > 0) F[I][J] /= area[I];
  return F;
}

// A flat polygon mesh (fan) with the given CCW vertices, as one node.
inline MeshSpec fanMesh(const std::string& name, const std::vector<glm::vec3>& ring,
                        int material = -1) {
  MeshSpec m;
  m.name = name;
  m.positions = ring;
  for (uint32_t k = 1; k + 1 < ring.size(); ++k) m.indices.insert(m.indices.end(), {0, k, k + 1});
  m.material = material;
  return m;
}

struct TestScene {
  Level level;
  Surfaces surfaces;
  Patches patches;
};

// Level file -> surfaces -> patches, as the commands do.
inline TestScene loadScene(const std::string& path, double patchSize,
                           double maxReflectance = 0.99) {
  TestScene s;
  s.level = loadLevel(path);
  s.surfaces = buildSurfaces(s.level);
  PatchSettings ps;
  ps.patchSize = patchSize;
  ps.maxReflectance = maxReflectance;
  s.patches = buildPatches(s.level, s.surfaces, ps);
  return s;
}

inline TestScene makeScene(const GltfBuilder& b, double patchSize, double maxReflectance = 0.99) {
  const std::string path = tempDir() + "/scene.gltf";
  b.write(path);
  return loadScene(path, patchSize, maxReflectance);
}

inline std::vector<std::vector<double>> nodeFormFactors(const TestScene& s,
                                                        const FormFactorSettings& fs,
                                                        unsigned threads = 0) {
  FormFactorMatrix m = computeFormFactorMatrix(s.patches, fs, s.level.size(), threads);
  return nodeMatrix(s.patches, m, s.level.nodes.size());
}

}  // namespace baker::test
