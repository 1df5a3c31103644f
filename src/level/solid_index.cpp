#include "level/solid_index.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

namespace baker {

SolidIndex::SolidIndex(std::vector<ConvexVolume> solids) : solids_(std::move(solids)) {
  if (solids_.empty()) return;
  lo_ = solids_[0].lo;
  hi_ = solids_[0].hi;
  for (const ConvexVolume& v : solids_) {
    lo_ = glm::min(lo_, v.lo);
    hi_ = glm::max(hi_, v.hi);
  }
  // Cubic cells, about 2 cbrt(n) along the longest side: a brush of a map's usual size then
  // overlaps a few cells, and a cell holds a few brushes.
  const glm::dvec3 ext = hi_ - lo_;
  const double longest = std::max({ext.x, ext.y, ext.z});
  const int along = std::clamp(int(std::ceil(2.0 * std::cbrt(double(solids_.size())))), 1, 64);
  cell_ = longest > 0.0 ? longest / along : 1.0;
  for (int a = 0; a < 3; ++a) dims_[size_t(a)] = std::clamp(int(std::ceil(ext[a] / cell_)), 1, 64);
  const size_t cells = size_t(dims_[0]) * size_t(dims_[1]) * size_t(dims_[2]);
  // Two passes (count, then fill) into one array of solid indices per cell.
  std::vector<uint32_t> count(cells + 1, 0);
  for (int pass = 0; pass < 2; ++pass) {
    if (pass == 1) {
      cellStart_.assign(cells + 1, 0);
      for (size_t c = 0; c < cells; ++c) cellStart_[c + 1] = cellStart_[c] + count[c];
      cellSolids_.resize(cellStart_[cells]);
      std::fill(count.begin(), count.end(), 0);
    }
    for (uint32_t v = 0; v < solids_.size(); ++v) {
      const std::array<int, 3> a = cellOf(solids_[v].lo), b = cellOf(solids_[v].hi);
      for (int z = a[2]; z <= b[2]; ++z)
        for (int y = a[1]; y <= b[1]; ++y)
          for (int x = a[0]; x <= b[0]; ++x) {
            const size_t c = cellIndex({x, y, z});
            if (pass == 1) cellSolids_[cellStart_[c] + count[c]] = v;
            ++count[c];
          }
    }
  }
}

std::array<int, 3> SolidIndex::cellOf(const glm::dvec3& p) const {
  std::array<int, 3> c{};
  for (int a = 0; a < 3; ++a)
    c[size_t(a)] = int(std::clamp(std::floor((p[a] - lo_[a]) / cell_), 0.0,
                                  double(dims_[size_t(a)] - 1)));  // clamped before the cast
  return c;
}

size_t SolidIndex::cellIndex(const std::array<int, 3>& c) const {
  return (size_t(c[2]) * size_t(dims_[1]) + size_t(c[1])) * size_t(dims_[0]) + size_t(c[0]);
}

bool SolidIndex::contains(const glm::dvec3& p) const {
  if (solids_.empty() || !(p.x >= lo_.x && p.y >= lo_.y && p.z >= lo_.z && p.x <= hi_.x &&
                           p.y <= hi_.y && p.z <= hi_.z))
    return false;  // outside every solid's bounds (and not a NaN)
  const size_t cell = cellIndex(cellOf(p));
  for (uint32_t k = cellStart_[cell]; k < cellStart_[cell + 1]; ++k)
    if (solids_[cellSolids_[k]].contains(p)) return true;
  return false;
}

namespace {

// A node's triangles as a convex solid, or no planes when they are not a closed, outward, convex
// mesh.
ConvexVolume convexVolumeOf(const Level& level, const std::vector<uint32_t>& triangles) {
  using Key = std::array<double, 3>;
  auto key = [](const glm::dvec3& p) { return Key{p.x, p.y, p.z}; };
  std::map<std::pair<Key, Key>, int> edges;  // directed, by exact corner positions
  ConvexVolume v;
  v.lo = glm::dvec3(INFINITY);
  v.hi = glm::dvec3(-INFINITY);
  for (const uint32_t t : triangles)
    for (int k = 0; k < 3; ++k) {
      const glm::dvec3& a = level.cornerPosition[3 * t + k];
      ++edges[{key(a), key(level.cornerPosition[3 * t + (k + 1) % 3])}];
      v.lo = glm::min(v.lo, a);
      v.hi = glm::max(v.hi, a);
    }
  for (const auto& [e, count] : edges) {
    const auto back = edges.find({e.second, e.first});
    if (count != 1 || back == edges.end() || back->second != 1) return {};  // open or non-manifold
  }
  // Corners may sit off a face's plane by their float rounding (positionNoise) and the plane's.
  const double tol = 4.0 * level.positionNoise + 1e-9 * glm::length(v.hi - v.lo);
  for (const uint32_t t : triangles) {
    const glm::dvec3 &a = level.cornerPosition[3 * t], &b = level.cornerPosition[3 * t + 1],
                     &c = level.cornerPosition[3 * t + 2];
    const glm::dvec3 n = glm::normalize(glm::cross(b - a, c - a));
    const double d = glm::dot(n, a);
    if (!std::isfinite(d)) return {};
    for (const uint32_t u : triangles)
      for (int k = 0; k < 3; ++k)
        if (glm::dot(n, level.cornerPosition[3 * u + k]) - d > tol) return {};  // not convex
    bool known = false;
    for (const glm::dvec4& q : v.planes)
      known = known || (glm::dot(glm::dvec3(q), n) > 1.0 - 1e-12 && std::abs(q.w - d) <= tol);
    if (!known) v.planes.push_back(glm::dvec4(n, d + tol));
  }
  return v;
}

}  // namespace

std::vector<ConvexVolume> closedConvexMeshes(const Level& level) {
  // At most kMaxTriangles a node: the convexity test is quadratic, and a level's boxes and
  // pillars have a few dozen.
  constexpr size_t kMaxTriangles = 512;
  std::vector<std::vector<uint32_t>> byNode(level.nodes.size());
  std::vector<uint8_t> twoSided(level.nodes.size(), 0);
  for (uint32_t t = 0; t < level.triangleCount(); ++t) {
    byNode[level.triangleNode[t]].push_back(t);
    twoSided[level.triangleNode[t]] |= level.materials[level.triangleMaterial[t]].doubleSided;
  }
  std::vector<ConvexVolume> out;
  for (size_t n = 0; n < byNode.size(); ++n) {
    const size_t count = byNode[n].size();
    if (twoSided[n] || count < 4 || count > kMaxTriangles) continue;  // a tetrahedron at least
    ConvexVolume v = convexVolumeOf(level, byNode[n]);
    if (!v.planes.empty()) out.push_back(std::move(v));
  }
  return out;
}

}  // namespace baker
