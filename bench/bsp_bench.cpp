// Segments per second: the solid BSP against Embree (rtcOccluded1 and 8-wide packets) on the
// same random segments between empty points of closed levels, and BSP statistics for several
// plane-choice weightings. Usage: bsp_bench [SEGMENTS]
#include <embree3/rtcore.h>

#include <chrono>
#include <cstdio>
#include <random>

#include "bspray/bsp.h"
#include "bspray/portals.h"
#include "light/light.h"
#include "scenes.h"

using namespace baker;
using namespace baker::test;

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// A sealed 10 x 10 x 3 room with a k x k grid of closed boxes floating above the floor.
GltfBuilder sealedFurnished(int k) {
  GltfBuilder b;
  b.addMesh(roomBox("room", {0, 0, 0}, {10, 10, 3}, -1));
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const float x = 0.5f + 9.0f * i / k, y = 0.5f + 9.0f * j / k, s = 9.0f / k * 0.6f;
      MeshSpec box = roomBox("box", {x, y, 0.2f + 0.1f * ((i + j) % 5)},
                             {x + s, y + s * 0.8f, 1.0f + 0.3f * ((i * j) % 4)}, -1);
      for (size_t t = 0; t < box.indices.size(); t += 3)
        std::swap(box.indices[t + 1], box.indices[t + 2]);
      b.addMesh(box);
    }
  return b;
}

// Bundles as the lightmaps trace them: kBundle segments from one empty point to points scattered
// within 2% of the level's size around another (the points of one emitter seen from a texel),
// through the BSP's walk and Embree's one-origin query (rtcOccluded8 marked coherent).
void bundles(const char* name, const TestScene& s, const SolidBsp& bsp,
             const EmbreeOccluder& embree, int N) {
  constexpr int kBundle = 16;
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(0.001, 0.999), v(-1.0, 1.0);
  const glm::dvec3 lo = s.level.boundsMin, ext = s.level.boundsMax - s.level.boundsMin;
  const double r = 0.02 * s.level.size();
  auto empty = [&](const glm::dvec3& p) {
    return glm::all(glm::greaterThan(p, lo)) && glm::all(glm::lessThan(p, lo + ext)) &&
           !bsp.solidAt(p);
  };
  std::vector<glm::dvec3> origin, ends;
  while (int(ends.size()) < N) {
    const glm::dvec3 p = lo + glm::dvec3(u(rng), u(rng), u(rng)) * ext;
    const glm::dvec3 q = lo + glm::dvec3(u(rng), u(rng), u(rng)) * ext;
    if (!empty(p) || !empty(q)) continue;
    origin.push_back(p);
    for (int k = 0; k < kBundle;) {
      const glm::dvec3 e = q + r * glm::dvec3(v(rng), v(rng), v(rng));
      if (!empty(e)) continue;
      ends.push_back(e);
      ++k;
    }
  }
  const size_t bundlesN = origin.size();
  std::vector<uint8_t> single(ends.size()), embreeHit(ends.size());
  double t0 = now();
  for (size_t b = 0; b < bundlesN; ++b)
    for (int k = 0; k < kBundle; ++k)
      single[b * kBundle + k] = bsp.occluded(origin[b], ends[b * kBundle + k]);
  const double tSingle = now() - t0;
  t0 = now();
  for (size_t b = 0; b < bundlesN; ++b)
    embree.occludedMany(origin[b], &ends[b * kBundle], kBundle, &embreeHit[b * kBundle]);
  const double tEmbree = now() - t0;
  size_t hitsS = 0, hitsE = 0;
  for (size_t k = 0; k < ends.size(); ++k) {
    hitsS += single[k];
    hitsE += embreeHit[k];
  }
  const double M = double(ends.size()) / 1e6;
  std::printf(
      "| %s, bundles of %d | BSP | %.2f M/s | %zu occluded |\n| %s, bundles of %d | Embree "
      "rtcOccluded8 coherent | %.2f M/s | %zu |\n",
      name, kBundle, M / tSingle, hitsS, name, kBundle, M / tEmbree, hitsE);
}

void run(const char* name, const TestScene& s, int N) {
  const SolidBsp bsp = buildSolidBsp(s.level, s.surfaces);
  std::printf(
      "\n%s: %zu triangles; BSP %lu nodes, depth %u, %lu polygons after splits, built in %.3f s\n",
      name, s.level.triangleCount(), (unsigned long)bsp.stats.nodes, bsp.stats.depth,
      (unsigned long)bsp.stats.polygonsAfterSplits, bsp.stats.seconds);
  // Portals and the flood fill (issue 7's reachability), from a light at the first empty point
  // of the level's diagonal (the closed Cornell box has its own lamp).
  {
    Level lit = s.level;
    for (double t = 0.05; t < 1.0; t += 0.05) {
      const glm::dvec3 p = lit.boundsMin + t * (lit.boundsMax - lit.boundsMin);
      if (bsp.solidAt(p)) continue;
      PunctualLight l;
      l.name = "probe";
      l.position = p;
      lit.lights.push_back(l);
      break;
    }
    const Reachability r = findReachable(lit, s.patches, bsp, lightPoints(lit));
    std::printf(
        "portals: %lu empty leaves, %lu portals, %lu regions (%lu lit), %lu unreachable patches, "
        "%.4f s (%zu patches)\n",
        (unsigned long)r.emptyLeaves, (unsigned long)r.portals, (unsigned long)r.regions,
        (unsigned long)r.litRegions, (unsigned long)r.unreachablePatches, r.seconds,
        s.patches.size());
  }
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(0.001, 0.999);
  std::vector<glm::dvec3> a, b;
  while (int(a.size()) < N) {
    const glm::dvec3 p = s.level.boundsMin + glm::dvec3(u(rng), u(rng), u(rng)) *
                                                 (s.level.boundsMax - s.level.boundsMin);
    const glm::dvec3 q = s.level.boundsMin + glm::dvec3(u(rng), u(rng), u(rng)) *
                                                 (s.level.boundsMax - s.level.boundsMin);
    if (bsp.solidAt(p) || bsp.solidAt(q)) continue;
    a.push_back(p);
    b.push_back(q);
  }

  double t0 = now();
  int hits = 0;
  for (int k = 0; k < N; ++k) hits += bsp.occluded(a[k], b[k]);
  const double tBsp = now() - t0;
  const EmbreeOccluder embree(s.patches, s.level.size());
  t0 = now();
  int hitsE = 0;
  for (int k = 0; k < N; ++k) hitsE += embree.occluded(a[k], b[k]);
  const double tEmbree = now() - t0;
  // Packets of 8 through the raw API, on the same geometry.
  RTCDevice dev = rtcNewDevice("verbose=0");
  RTCScene scene = rtcNewScene(dev);
  RTCGeometry g = rtcNewGeometry(dev, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
      g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, s.level.cornerPosition.size()));
  for (size_t v = 0; v < s.level.cornerPosition.size(); ++v)
    for (int c = 0; c < 3; ++c) vb[3 * v + c] = float(s.level.cornerPosition[v][c]);
  uint32_t* ib = static_cast<uint32_t*>(rtcSetNewGeometryBuffer(
      g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, s.level.triangleCount()));
  for (uint32_t i = 0; i < 3 * s.level.triangleCount(); ++i) ib[i] = i;
  rtcCommitGeometry(g);
  rtcAttachGeometry(scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(scene);
  t0 = now();
  int hitsP = 0;
  for (int k = 0; k + 8 <= N; k += 8) {
    alignas(32) RTCRay8 r;  // rtcOccluded8 needs 32-byte aligned rays and masks
    alignas(32) int valid[8];
    for (int l = 0; l < 8; ++l) {
      const glm::dvec3 d = b[k + l] - a[k + l];
      const double len = glm::length(d);
      valid[l] = -1;
      r.org_x[l] = float(a[k + l].x);
      r.org_y[l] = float(a[k + l].y);
      r.org_z[l] = float(a[k + l].z);
      r.dir_x[l] = float(d.x / len);
      r.dir_y[l] = float(d.y / len);
      r.dir_z[l] = float(d.z / len);
      r.tnear[l] = float(embree.offset());
      r.tfar[l] = float(len - embree.offset());
      r.mask[l] = ~0u;
      r.time[l] = 0;
      r.flags[l] = 0;
      r.id[l] = 0;
    }
    RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    rtcOccluded8(valid, scene, &ctx, &r);
    for (int l = 0; l < 8; ++l) hitsP += !(r.tfar[l] >= 0.0f);
  }
  const double tPacket = now() - t0;
  rtcReleaseScene(scene);
  rtcReleaseDevice(dev);
  std::printf(
      "| %s | BSP | %.2f M/s | %d occluded |\n| %s | Embree rtcOccluded1 | %.2f M/s | %d |\n| %s | "
      "Embree rtcOccluded8 | %.2f M/s | %d |\n",
      name, N / tBsp / 1e6, hits, name, N / tEmbree / 1e6, hitsE, name, N / tPacket / 1e6, hitsP);
  bundles(name, s, bsp, embree, N);
  for (const BspWeights& w : {BspWeights{8, 1, 2, 24}, BspWeights{1, 8, 2, 24},
                              BspWeights{32, 0, 0, 24}, BspWeights{32, 0, 0, 0}}) {
    const SolidBsp t = buildSolidBsp(s.level, s.surfaces, w);
    t0 = now();
    int h = 0;
    for (int k = 0; k < N; ++k) h += t.occluded(a[k], b[k]);
    std::printf(
        "|   weights split %g balance %g coplanar %g candidates %d | %lu nodes | depth %u | %lu "
        "polygons | build %.3f s | %.2f M seg/s |\n",
        w.split, w.balance, w.coplanar, w.candidates, (unsigned long)t.stats.nodes, t.stats.depth,
        (unsigned long)t.stats.polygonsAfterSplits, t.stats.seconds, N / (now() - t0) / 1e6);
  }
}

}  // namespace

int main(int argc, char** argv) {
  const int N = argc > 1 ? std::atoi(argv[1]) : 1000000;
  const std::string src = std::getenv("BAKER_SOURCE_DIR") ? std::getenv("BAKER_SOURCE_DIR") : ".";
  run("cornell_box_closed", loadScene(src + "/data/cornell/cornell_box_closed.gltf", 1.0), N);
  run("sealed room, 8 x 8 boxes", makeScene(sealedFurnished(8), 10.0), N);
  run("sealed room, 20 x 20 boxes", makeScene(sealedFurnished(20), 10.0), N);
  return 0;
}
