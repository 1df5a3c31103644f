// Lightmaps against closed forms (inverse square law, a point light's hard shadow, the
// point-to-rectangle form factor of Howell B-3), against the patch solution (a second method),
// and the written files against their own structure (tinygltf, baker's loader, OpenImageIO).
#include "lightmap/lightmap.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cmath>
#include <filesystem>

#include "bspray/bsp.h"
#include "bspray/occluder.h"
#include "bspray/portals.h"
#include "ff_util.h"
#include "hemicube/hemicube.h"
#include "light/light.h"
#include "pipeline/pipeline.h"
#include "reference/pathtrace.h"
#include "solver/solver.h"

using namespace baker;
using namespace baker::test;

namespace {

// The patches' exposed shares as the pipeline measures them (exposedEyes) for the lightmaps.
std::vector<double> contactShares(const TestScene& s, const Occluder& occ) {
  return exposedEyes(s.patches, occ, 1, 0).share;
}

struct Baked {
  TestScene scene;
  Radiosity solution;
  DirectSplit split;
  Lightmaps maps;
};

// The pipeline as `baker bake` runs it: punctual lights, texel-emitter split, progressive
// solve on hemicube rows, lightmaps; shadows by Embree.
Baked bake(TestScene scene, LightmapSettings ls) {
  Baked b{std::move(scene), {}, {}, {}};
  const TestScene& s = b.scene;
  EmbreeOccluder occ(s.patches, s.level.size());
  const auto H0 = patchDirectIrradiance(s.level, s.patches, occ, 1, 1, 0);
  b.split =
      chooseDirectSplit(s.level, s.surfaces, s.patches, ls.texelEmitterBudget, ls.emitterPoints);
  FormFactorSettings fs;
  auto engine = makeFormFactorEngine(s.patches, fs, s.level.size());
  SolverSettings ss;
  ss.tolerance = 1e-6;
  ss.directEmitters = b.split.texelEmitter;
  b.solution = solveProgressive(s.patches, *engine, H0, ss);
  b.maps = bakeLightmaps(s.level, s.surfaces, s.patches, b.solution, occ, contactShares(s, occ),
                         b.split, {}, ls);
  return b;
}

// World position of the centre of texel (i, j) of surface sid.
glm::dvec3 texelCentre(const Baked& b, SurfaceId sid, int i, int j) {
  const SurfaceLightmap& m = b.maps.surfaces[sid];
  return b.scene.surfaces.surfaces[sid].fromPlane(m.origin +
                                                  m.texelSize * glm::dvec2(i + 0.5, j + 0.5));
}

template <class F>
void forEachTexel(const Baked& b, SurfaceId sid, F f) {
  const SurfaceLightmap& m = b.maps.surfaces[sid];
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      const uint64_t t = m.firstTexel + uint64_t(j) * m.width + i;
      f(i, j, t);
    }
}

SurfaceId surfaceOfNode(const TestScene& scene, const std::string& node) {
  for (SurfaceId s = 0; s < scene.surfaces.surfaces.size(); ++s)
    if (scene.level.nodes[scene.surfaces.surfaces[s].node].name == node) return s;
  ADD_FAILURE() << "no surface on node " << node;
  return 0;
}
SurfaceId surfaceOfNode(const Baked& b, const std::string& node) {
  return surfaceOfNode(b.scene, node);
}

// A closed box [-a, a]^2 x [lo, hi], faces outward.
MeshSpec boxMesh(const std::string& name, float a, float lo, float hi, int material) {
  MeshSpec m;
  m.name = name;
  m.material = material;
  const std::vector<std::vector<glm::vec3>> faces = {
      {{-a, -a, hi}, {a, -a, hi}, {a, a, hi}, {-a, a, hi}},
      {{-a, a, lo}, {a, a, lo}, {a, -a, lo}, {-a, -a, lo}},
      {{a, -a, lo}, {a, a, lo}, {a, a, hi}, {a, -a, hi}},
      {{-a, a, lo}, {-a, -a, lo}, {-a, -a, hi}, {-a, a, hi}},
      {{a, a, lo}, {-a, a, lo}, {-a, a, hi}, {a, a, hi}},
      {{-a, -a, lo}, {a, -a, lo}, {a, -a, hi}, {-a, -a, hi}}};
  for (const auto& f : faces) {
    const uint32_t base = uint32_t(m.positions.size());
    m.positions.insert(m.positions.end(), f.begin(), f.end());
    m.indices.insert(m.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  return m;
}

// Two sealed grey rooms side by side, 1 cm apart (a wall 1 cm thick; coincident walls would
// make non-manifold edges, so no closed level), a small emitting cube hanging in room A.
GltfBuilder twoSealedRooms() {
  GltfBuilder b;
  const int grey = b.addMaterial({"grey", glm::dvec3(0.5)});
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.0), glm::dvec3(1.0), 5.0});
  b.addMesh(roomBox("roomA", {0, 0, 0}, {1, 1, 1}, grey));
  b.addMesh(roomBox("roomB", {1.01f, 0, 0}, {2, 1, 1}, grey));
  MeshSpec cube = boxMesh("lamp", 0.05f, 0.8f, 0.9f, lamp);
  cube.translation = {0.5, 0.5, 0.0};
  b.addMesh(cube);
  return b;
}

}  // namespace

TEST(Lightmaps, FloorUnderAPointLightFollowsTheInverseSquareLaw) {
  // A black floor (no interreflection) under a point light. Every full texel samples its centre,
  // so H must be I cos(theta) / r^2 there; texels are stored in float, so the tolerance is a few
  // float ulps (1e-6 relative), far inside the 1%.
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, black));
  b.addPointLight("bulb", {0.3, -0.4, 2.0}, 10.0, {1.0, 0.5, 0.25});
  LightmapSettings ls;
  ls.texelSize = 0.05;
  Baked r = bake(makeScene(b, 0.5), ls);
  const SurfaceId floor = surfaceOfNode(r, "floor");
  int full = 0;
  forEachTexel(r, floor, [&](int i, int j, uint64_t t) {
    if (r.maps.coverage[t] < 1.0f) return;
    const glm::dvec3 x = texelCentre(r, floor, i, j), d = glm::dvec3(0.3, -0.4, 2.0) - x;
    const double rr = glm::length(d), expect = 10.0 * (d.z / rr) / (rr * rr);
    EXPECT_NEAR(r.maps.H[t].x, expect, 1e-6 * expect) << "texel " << i << ", " << j;
    EXPECT_NEAR(r.maps.H[t].z, 0.25 * expect, 1e-6 * expect);
    ++full;
  });
  EXPECT_EQ(full, 80 * 80);
}

// The solid angle of the rectangle [x0, x1] x [y0, y1] of the plane z = 0 seen from (0, 0, h):
// for a rectangle with a corner below the eye, atan(a b / (h sqrt(h^2 + a^2 + b^2))), odd in a
// and b, so any rectangle is the signed sum over its four corners.
double rectangleSolidAngle(double x0, double x1, double y0, double y1, double h) {
  auto corner = [h](double a, double b) {
    return std::atan(a * b / (h * std::sqrt(h * h + a * a + b * b)));
  };
  return corner(x1, y1) - corner(x0, y1) - corner(x1, y0) + corner(x0, y0);
}

TEST(Lightmaps, PatchesTakeTheMeanDirectLightOfTheTexelPointsInsideThem) {
  // The patches' direct light from the texels' sample points (TexelDirect), and from the
  // patches' own points (patchGaussSamples), against the closed form: a point light of
  // intensity I at height h over a floor gives a patch the mean irradiance I Omega / A, Omega the
  // patch's solid angle from the light (the integral of I cos / r^2 over it). The light is low
  // (h = 0.6 over 0.5 patches), so the irradiance changes by up to 60% across a patch; 0.048
  // texels put 10 or 11 texel centres across a patch, not symmetrically. Measured worst patch:
  // the plane through the texel points at the patch's centroid 0.95% (their plain mean 3.8%, so
  // the bound of 1.5% fails it); the patches' own 2 x 2 / 4 x 4 Gauss-Legendre points 0.57%
  // (sub-cell centroids, as before, 3.0%, so the bound of 1% fails them). A strip narrower than
  // three texels keeps the patch's own points.
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, black));
  b.addMesh(quadXY("strip", {-2, 2.2f}, {2, 2.28f}, 0, false, black));
  const glm::dvec3 light(0.13, -0.21, 0.6);
  b.addPointLight("bulb", light, 10.0);
  const TestScene s = makeScene(b, 0.5);
  EmbreeOccluder occ(s.patches, s.level.size());
  LightmapSettings ls;
  ls.texelSize = 0.048;
  const TexelDirect d = lightTexelsDirect(s.level, s.surfaces, s.patches, occ, {}, DirectSplit{},
                                          SourceRegions{}, ls);
  const auto grid = patchDirectIrradiance(s.level, s.patches, occ, 4, 16, 0);
  const SurfaceLightmap& m = d.maps.surfaces[surfaceOfNode(s, "floor")];
  double worst = 0.0, worstGrid = 0.0, worstMean = 0.0;
  int covered = 0;
  for (PatchId p = 0; p < s.patches.size(); ++p) {
    if (s.level.nodes[s.patches.node[p]].name == "strip") {
      EXPECT_FALSE(d.patchCovered[p]) << "a patch 0.08 wide, under two texels across";
      continue;
    }
    ASSERT_TRUE(d.patchCovered[p]) << "patch " << p;
    ++covered;
    glm::dvec2 lo(INFINITY), hi(-INFINITY);
    for (uint32_t v = s.patches.vertexOffsets[s.patches.pieceOffsets[p]];
         v < s.patches.vertexOffsets[s.patches.pieceOffsets[p + 1]]; ++v) {
      lo = glm::min(lo, glm::dvec2(s.patches.vertices[v]));
      hi = glm::max(hi, glm::dvec2(s.patches.vertices[v]));
    }
    const double expect = 10.0 *
                          rectangleSolidAngle(lo.x - light.x, hi.x - light.x, lo.y - light.y,
                                              hi.y - light.y, light.z) /
                          s.patches.area[p];
    EXPECT_EQ(d.patchCarried[p], glm::dvec3(0.0));  // no emitting surface
    // The plain mean of I cos / r^2 at the texel centres inside the patch, for comparison.
    double sum = 0.0;
    int n = 0;
    for (int j = 0; j < m.height; ++j)
      for (int i = 0; i < m.width; ++i) {
        const glm::dvec2 q = m.origin + m.texelSize * glm::dvec2(i + 0.5, j + 0.5);
        if (q.x < lo.x || q.x >= hi.x || q.y < lo.y || q.y >= hi.y) continue;
        const glm::dvec3 v = light - glm::dvec3(q, 0.0);
        sum += 10.0 * v.z / std::pow(glm::length(v), 3.0);
        ++n;
      }
    worstMean = std::max(worstMean, std::abs(sum / n / expect - 1.0));
    worst = std::max(worst, std::abs(d.patchOther[p].x / expect - 1.0));
    worstGrid = std::max(worstGrid, std::abs(grid[p].x / expect - 1.0));
    EXPECT_NEAR(d.patchOther[p].x, expect, 1.5e-2 * expect) << "patch " << p;
    EXPECT_NEAR(grid[p].x, expect, 1e-2 * expect) << "patch " << p;
  }
  EXPECT_EQ(covered, 64);
  std::printf(
      "texel points: plane worst %.3f%%, plain mean worst %.3f%%; the patches' own grid: "
      "worst %.3f%%\n",
      100 * worst, 100 * worstMean, 100 * worstGrid);
}

TEST(Lightmaps, FloatingBoxCastsAHardShadowOfTheRightSize) {
  // A box over [-0.25, 0.25]^2 x [0.5, 1] under a point light at (0, 0, 2): its top face's
  // edges project to the square [-0.5, 0.5]^2 on the floor (similar triangles, ratio 2). Black
  // materials, so shadowed texels are exactly 0 and lit ones exactly the inverse-square value.
  // Texels whose whole square is on one side of the shadow edge must be classified exactly;
  // only texels the edge crosses may take values in between (with supersampling, by their
  // shadowed share), so the penumbra band is at most one texel wide.
  for (int ss : {1, 4}) {
    SCOPED_TRACE("supersample " + std::to_string(ss));
    GltfBuilder b;
    const int black = b.addMaterial({"black", glm::dvec3(0.0)});
    b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, black));
    b.addMesh(boxMesh("box", 0.25f, 0.5f, 1.0f, black));
    b.addPointLight("bulb", {0, 0, 2}, 10.0);
    LightmapSettings ls;
    ls.texelSize = 0.04;
    ls.supersample = ss;
    Baked r = bake(makeScene(b, 0.5), ls);
    const SurfaceId floor = surfaceOfNode(r, "floor");
    const double ts = r.maps.surfaces[floor].texelSize;
    int dark = 0, lit = 0, band = 0;
    forEachTexel(r, floor, [&](int i, int j, uint64_t t) {
      if (r.maps.coverage[t] < 1.0f) return;
      const glm::dvec3 x = texelCentre(r, floor, i, j);
      // A lit texel is the mean of the inverse-square value over its ss x ss sample points.
      double full = 0.0;
      for (int q = 0; q < ss * ss; ++q) {
        const glm::dvec3 p =
            x + ts * glm::dvec3((q % ss + 0.5) / ss - 0.5, (q / ss + 0.5) / ss - 0.5, 0.0);
        const glm::dvec3 d = glm::dvec3(0, 0, 2) - p;
        const double rr = glm::length(d);
        full += 10.0 * (d.z / rr) / (rr * rr) / (ss * ss);
      }
      // Texel square [x - ts/2, x + ts/2]^2 against the shadow square [-0.5, 0.5]^2.
      const double inner = std::max(std::abs(x.x), std::abs(x.y)) + 0.5 * ts;  // farthest corner
      const double outer = std::max(std::abs(x.x), std::abs(x.y)) - 0.5 * ts;  // nearest side
      if (inner < 0.5 - 1e-9) {
        EXPECT_EQ(r.maps.H[t].x, 0.0f) << "texel at " << x.x << ", " << x.y;
        ++dark;
      } else if (outer > 0.5 + 1e-9) {
        EXPECT_NEAR(r.maps.H[t].x, full, 1e-6 * full) << "texel at " << x.x << ", " << x.y;
        ++lit;
      } else {
        EXPECT_GE(r.maps.H[t].x, 0.0f);
        EXPECT_LE(r.maps.H[t].x, full * (1 + 1e-6));
        ++band;
      }
    });
    EXPECT_GT(dark, 400);
    EXPECT_GT(lit, 5000);
    EXPECT_GT(band, 0);
    // The band is the ring of texels the square's edge crosses: 4 sides of 1 / 0.04 = 25 texels
    // each, at most two texels thick where the edge lies on a texel boundary.
    EXPECT_LE(band, 4 * 2 * 27);
  }
}

TEST(Lightmaps, AreaLightMatchesThePointToRectangleFormFactor) {
  // A 0.6 x 0.4 emitter (E = 2) facing down at height 1 over a black floor. Per texel H must be
  // E F(point -> rectangle), F from Howell B-3 by superposition of four corner rectangles. The
  // texel emitter's form factor is Lambert's contour integral: exact, so the tolerance is
  // float storage (1e-6 relative) plus the 1e-12 absolute rounding of the closed form.
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.0), glm::dvec3(1.0), 2.0});
  b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, black));
  b.addMesh(quadXY("lamp", {-0.3f, -0.1f}, {0.3f, 0.3f}, 1.0f, true, lamp));
  LightmapSettings ls;
  ls.texelSize = 0.1;
  Baked r = bake(makeScene(b, 0.1), ls);
  EXPECT_EQ(r.split.texelEmitterSurfaces, 1u);
  const SurfaceId floor = surfaceOfNode(r, "floor");
  auto G = [](double a, double bb) {
    if (a == 0.0 || bb == 0.0) return 0.0;
    return (a > 0 ? 1.0 : -1.0) * (bb > 0 ? 1.0 : -1.0) *
           ffPointToCornerRectangle(std::abs(a), std::abs(bb), 1.0);
  };
  int n = 0;
  forEachTexel(r, floor, [&](int i, int j, uint64_t t) {
    if (r.maps.coverage[t] < 1.0f) return;
    const glm::dvec3 x = texelCentre(r, floor, i, j);
    const double x0 = -0.3 - x.x, x1 = 0.3 - x.x, y0 = -0.1 - x.y, y1 = 0.3 - x.y;
    const double F = G(x1, y1) - G(x0, y1) - G(x1, y0) + G(x0, y0);
    EXPECT_NEAR(r.maps.H[t].y, 2.0 * F, 1e-6 * 2.0 * F + 1e-12)
        << "texel at " << x.x << ", " << x.y;
    ++n;
  });
  EXPECT_EQ(n, 40 * 40);
}

TEST(Lightmaps, CornellBoxTexelsAgreeWithThePatchSolutionAndFilesAreWhole) {
  const std::string src = std::getenv("BAKER_SOURCE_DIR") ? std::getenv("BAKER_SOURCE_DIR") : ".";
  LightmapSettings ls;
  ls.texelSize = 0.01;
  ls.supersample = 2;
  Baked r = bake(loadScene(src + "/data/cornell/cornell_box.gltf", 0.05), ls);
  const Lightmaps& m = r.maps;
  const Patches& P = r.scene.patches;

  // No NaN, nothing negative, and every texel of a lit surface filled (padding by dilation).
  for (const glm::vec3& h : m.H)
    for (int c = 0; c < 3; ++c) {
      ASSERT_TRUE(std::isfinite(h[c]));
      ASSERT_GE(h[c], 0.0f);
    }
  for (SurfaceId s = 0; s < m.surfaces.size(); ++s) {
    bool any = false;
    forEachTexel(r, s, [&](int, int, uint64_t t) { any = any || m.H[t].y > 0.0f; });
    if (!any) continue;
    forEachTexel(r, s, [&](int i, int j, uint64_t t) {
      EXPECT_GT(m.H[t].y, 0.0f) << "surface " << s << " texel " << i << ", " << j << " coverage "
                                << m.coverage[t];
    });
  }

  // A second method: the flux each node's texels receive against the patch solution's (per unit
  // of the node's area). Texels enclosed in a solid (the floor under the blocks) count nothing:
  // no light lands there, though they carry their neighbours' value for filtering. The patches'
  // direct part comes from hemicubes (0.5-2% pixel and proximity error at res 128), the texels'
  // from exact contour integrals, so they agree to a few percent, not to rounding (measured
  // texel/patch 0.986-1.001 over the nodes; bound 4%).
  const EmbreeOccluder occ(P, r.scene.level.size());
  std::vector<glm::dvec3> texelH(r.scene.level.nodes.size(), glm::dvec3(0.0)), patchH = texelH;
  std::vector<double> texelA(texelH.size(), 0.0), patchA(texelH.size(), 0.0);
  for (SurfaceId s = 0; s < m.surfaces.size(); ++s) {
    const NodeId node = r.scene.surfaces.surfaces[s].node;
    const double ta = m.surfaces[s].texelSize * m.surfaces[s].texelSize;
    const glm::dvec3 normal = r.scene.surfaces.surfaces[s].normal;
    forEachTexel(r, s, [&](int i, int j, uint64_t t) {
      texelA[node] += double(m.coverage[t]) * ta;
      if (m.coverage[t] > 0.0f && !occ.enclosed(texelCentre(r, s, i, j), normal))
        texelH[node] += double(m.coverage[t]) * ta * glm::dvec3(m.H[t]);
    });
  }
  for (PatchId p = 0; p < P.size(); ++p) {
    patchH[P.node[p]] += P.area[p] * r.solution.H[p];
    patchA[P.node[p]] += P.area[p];
  }
  for (NodeId n = 0; n < texelH.size(); ++n) {
    if (patchA[n] == 0.0) continue;
    SCOPED_TRACE(r.scene.level.nodes[n].name);
    EXPECT_NEAR(texelA[n], patchA[n], 1e-9 * patchA[n]);  // texel coverage is exact clipping
    for (int c = 0; c < 3; ++c) {
      const double a = texelH[n][c] / texelA[n], b = patchH[n][c] / patchA[n];
      EXPECT_NEAR(a, b, 0.04 * b) << "channel " << c;
      if (c == 0)
        std::printf("%-12s texel flux / patch flux %.4f\n", r.scene.level.nodes[n].name.c_str(),
                    a / b);
    }
  }

  // Colour bleeding: the white ceiling near the red (left, x = 0.55) wall is redder than near the
  // green (right, x = 0) wall, in red-to-green ratio, by a clear margin (a few percent would be
  // noise; the measured ratio differs by about 1.5x).
  const SurfaceId ceiling = surfaceOfNode(r, "ceiling");
  glm::dvec3 nearRed(0.0), nearGreen(0.0);
  forEachTexel(r, ceiling, [&](int i, int j, uint64_t t) {
    if (m.coverage[t] <= 0.0f) return;
    const glm::dvec3 x = texelCentre(r, ceiling, i, j);
    if (x.x > 0.50) nearRed += glm::dvec3(m.H[t]);
    if (x.x < 0.05) nearGreen += glm::dvec3(m.H[t]);
  });
  EXPECT_GT(nearRed.x / nearRed.y, 1.2 * nearGreen.x / nearGreen.y);
  EXPECT_GT(nearGreen.y / nearGreen.x, 1.2 * nearRed.y / nearRed.x);

  // The files: written whole, loadable, and consistent with the maps.
  const std::string dir = tempDir() + "/out";
  OutputSettings os;
  os.outDir = dir;
  os.perSurface = true;
  const WrittenFiles w = writeLightmapOutputs(r.scene.level, r.scene.surfaces, P, m, os);
  EXPECT_GT(w.exposure, 0.0);
  for (const std::string& f : w.files) EXPECT_TRUE(std::filesystem::exists(dir + "/" + f)) << f;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos)
        << "left behind: " << e.path();

  // EXR page 0 holds H exactly (float), at the texel's atlas position.
  {
    auto in = OIIO::ImageInput::open(dir + "/lightmap_0.exr");
    ASSERT_TRUE(in);
    const OIIO::ImageSpec& spec = in->spec();
    EXPECT_EQ(spec.width, m.atlasSize);
    EXPECT_EQ(spec.height, m.pageHeight[0]);
    std::vector<float> px(size_t(spec.width) * spec.height * 3);
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::FLOAT, px.data()));
    for (SurfaceId s = 0; s < m.surfaces.size(); ++s) {
      const SurfaceLightmap& sl = m.surfaces[s];
      if (sl.page != 0) continue;
      const int i = sl.width / 2, j = sl.height / 2;
      const float* v = &px[(size_t(sl.atlasY + j) * spec.width + size_t(sl.atlasX + i)) * 3];
      EXPECT_EQ(v[1], m.H[sl.firstTexel + uint64_t(j) * sl.width + i].y) << "surface " << s;
    }
  }

  // The baked .glb: tinygltf loads it (images decoded), and every primitive carries TEXCOORD_1
  // whose triangle centroids land on covered texels of their own surface.
  tinygltf::TinyGLTF loader;
  tinygltf::Model g;
  std::string err, warn;
  ASSERT_TRUE(loader.LoadBinaryFromFile(&g, &err, &warn, dir + "/baked.glb")) << err;
  EXPECT_TRUE(err.empty()) << err;
  ASSERT_EQ(g.images.size(), m.pages);
  EXPECT_EQ(g.images[0].width, m.atlasSize);
  EXPECT_EQ(g.images[0].height, m.pageHeight[0]);
  EXPECT_NE(std::find(g.extensionsUsed.begin(), g.extensionsUsed.end(), "KHR_materials_unlit"),
            g.extensionsUsed.end());
  size_t triangles = 0;
  for (const tinygltf::Mesh& mesh : g.meshes)
    for (const tinygltf::Primitive& prim : mesh.primitives) {
      ASSERT_TRUE(prim.attributes.count("POSITION") && prim.attributes.count("TEXCOORD_1") &&
                  prim.attributes.count("NORMAL") && prim.attributes.count("TEXCOORD_0"));
      const tinygltf::Material& mat = g.materials[size_t(prim.material)];
      EXPECT_EQ(mat.pbrMetallicRoughness.baseColorTexture.texCoord, 1);
      EXPECT_TRUE(mat.extensions.count("KHR_materials_unlit"));
      const tinygltf::Accessor& pa = g.accessors[size_t(prim.attributes.at("POSITION"))];
      const tinygltf::Accessor& ua = g.accessors[size_t(prim.attributes.at("TEXCOORD_1"))];
      ASSERT_EQ(pa.count, ua.count);
      EXPECT_EQ(pa.minValues.size(), 3u);
      const tinygltf::BufferView& uv = g.bufferViews[size_t(ua.bufferView)];
      ASSERT_LE(uv.byteOffset + ua.byteOffset + ua.count * 8,
                g.buffers[size_t(uv.buffer)].data.size());
      const float* f = reinterpret_cast<const float*>(
          &g.buffers[size_t(uv.buffer)].data[uv.byteOffset + ua.byteOffset]);
      const int page = mat.pbrMetallicRoughness.baseColorTexture.index;
      for (size_t t = 0; t + 2 < ua.count; t += 3) {
        const double u = (f[2 * t] + f[2 * t + 2] + f[2 * t + 4]) / 3.0,
                     v = (f[2 * t + 1] + f[2 * t + 3] + f[2 * t + 5]) / 3.0;
        ASSERT_GE(u, 0.0);
        ASSERT_LE(u, 1.0);
        ASSERT_GE(v, 0.0);
        ASSERT_LE(v, 1.0);
        const int px = int(u * m.atlasSize), py = int(v * m.pageHeight[size_t(page)]);
        bool covered = false;
        for (const SurfaceLightmap& sl : m.surfaces)
          if (int(sl.page) == page && px >= sl.atlasX && px < sl.atlasX + sl.width &&
              py >= sl.atlasY && py < sl.atlasY + sl.height)
            covered = m.coverage[sl.firstTexel + uint64_t(py - sl.atlasY) * sl.width +
                                 uint64_t(px - sl.atlasX)] > 0.0f;
        EXPECT_TRUE(covered) << "triangle centroid uv " << u << ", " << v;
        ++triangles;
      }
    }
  EXPECT_EQ(triangles, r.scene.surfaces.triangles.size());
  // baker's own loader reads it back as the same geometry.
  const Level again = loadLevel(dir + "/baked.glb");
  EXPECT_EQ(again.triangleCount(), r.scene.level.triangleCount());
  EXPECT_NEAR(again.size(), r.scene.level.size(), 1e-6 * r.scene.level.size());

  // preview.png: the Cornell camera's square view, red wall on the left, green on the right.
  auto in = OIIO::ImageInput::open(dir + "/preview.png");
  ASSERT_TRUE(in);
  const int W = in->spec().width, H = in->spec().height;
  EXPECT_EQ(W, H);  // the camera states aspect ratio 1
  std::vector<uint8_t> px(size_t(W) * H * 3);
  ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
  auto mean = [&](int x0, int x1, int y0, int y1) {
    glm::dvec3 s(0.0);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x)
        for (int c = 0; c < 3; ++c) s[c] += px[(size_t(y) * W + x) * 3 + c];
    return s / double((x1 - x0) * (y1 - y0));
  };
  const glm::dvec3 left = mean(W / 20, W / 8, H / 3, H / 2),
                   right = mean(W - W / 8, W - W / 20, H / 3, H / 2);
  // Measured (same settings, CLI bake): red wall region (159, 44, 18), green wall (82, 117, 27) in
  // sRGB codes (the Cornell lamp is yellowish, so green is only 1.4 x red there); the bounds leave
  // margin.
  EXPECT_GT(left.x, 2.0 * left.y) << "left wall should look red";
  EXPECT_GT(right.y, 1.25 * right.x) << "right wall should look green";
  EXPECT_GT(left.x, 60.0) << "and lit";
}

TEST(Lightmaps, NoLightLeaksThroughAWallWithEitherShadowMethod) {
  // Two sealed rooms with a lamp in A (twoSealedRooms): every object is a closed solid, so
  // the solid BSP applies. Room B can receive nothing: its texels must be exactly 0, with the BSP
  // and with Embree alike; room A is lit.
  TestScene scene = makeScene(twoSealedRooms(), 0.1);
  ASSERT_TRUE(checkClosed(scene.surfaces).closed);
  LightmapSettings ls;
  ls.texelSize = 0.02;
  for (const char* method : {"embree", "bsp"}) {
    SCOPED_TRACE(method);
    Baked r = bake(scene, ls);
    std::unique_ptr<Occluder> occ;
    if (std::string(method) == "bsp") {
      occ = std::make_unique<BspOccluder>(buildSolidBsp(r.scene.level, r.scene.surfaces));
    } else {
      occ = std::make_unique<EmbreeOccluder>(r.scene.patches, r.scene.level.size());
    }
    const Lightmaps maps =
        bakeLightmaps(r.scene.level, r.scene.surfaces, r.scene.patches, r.solution, *occ,
                      contactShares(r.scene, *occ), r.split, {}, ls);
    double litA = 0.0;
    for (SurfaceId s = 0; s < maps.surfaces.size(); ++s) {
      const std::string& node = r.scene.level.nodes[r.scene.surfaces.surfaces[s].node].name;
      const SurfaceLightmap& m = maps.surfaces[s];
      for (uint64_t t = m.firstTexel; t < m.firstTexel + uint64_t(m.width) * m.height; ++t) {
        if (node == "roomB") {
          ASSERT_EQ(maps.H[t].x, 0.0f) << "surface " << s << " of room B is lit";
        } else if (node == "roomA") {
          litA = std::max(litA, double(maps.H[t].x));
        }
      }
    }
    EXPECT_GT(litA, 0.05);  // about 5 W/m^2 x 0.06 m^2 of cube / (pi 0.8^2) below it
  }
}

TEST(Lightmaps, SourcesInOtherSealedRegionsAreNotTracedAndChangeNoTexel) {
  // Two sealed rooms 1 cm apart, an emitting cube in room A and a point light in room B: both
  // regions are lit, nothing is dark, but no texel of A can see B's light or B's texels A's
  // cube. With the region bound (bspray/portals.h) those rays are not traced; each of them
  // would have been blocked and added an exact 0, so every texel is bit-identical, with fewer rays.
  GltfBuilder b = twoSealedRooms();
  b.addPointLight("bulbB", {1.5, 0.5, 0.7}, 1.0);
  TestScene scene = makeScene(b, 0.1);
  LightmapSettings ls;
  ls.texelSize = 0.02;
  Baked r = bake(scene, ls);
  BspOccluder occ(buildSolidBsp(r.scene.level, r.scene.surfaces));
  const Reachability reach =
      findReachable(r.scene.level, r.scene.patches, occ.tree(), lightPoints(r.scene.level));
  ASSERT_TRUE(reach.decided) << reach.reason;
  EXPECT_EQ(reach.regions, 2u);
  EXPECT_EQ(reach.litRegions, 2u);
  EXPECT_EQ(reach.unreachablePatches, 0u);
  const std::vector<double> share = contactShares(r.scene, occ);
  const Lightmaps all = bakeLightmaps(r.scene.level, r.scene.surfaces, r.scene.patches, r.solution,
                                      occ, share, r.split, {}, ls);
  SourceRegions bounded;
  bounded.surface = surfaceRegions(r.scene.patches, reach);
  bounded.patch = reach.patchRegions;
  bounded.light = reach.lightRegions;
  const Lightmaps fewer = bakeLightmaps(r.scene.level, r.scene.surfaces, r.scene.patches,
                                        r.solution, occ, share, r.split, bounded, ls);
  ASSERT_EQ(all.H.size(), fewer.H.size());
  for (size_t t = 0; t < all.H.size(); ++t) ASSERT_EQ(all.H[t], fewer.H[t]) << "texel " << t;
  EXPECT_LT(fewer.shadowRays, all.shadowRays);
  std::printf("shadow rays: %lu with the region bound, %lu without\n",
              (unsigned long)fewer.shadowRays, (unsigned long)all.shadowRays);
}

TEST(Lightmaps, FinalGatherBringsTheFurnaceToItsClosedForm) {
  // The furnace: a closed room whose every wall emits E and reflects rho has H = E / (1 - rho)
  // at every point. Every wall is a texel emitter (an unlimited budget), so the texels' direct
  // light is E exactly and the field carries the reflected light alone, rho H: uniform, but
  // interpolated from patches whose rows split it between neighbours with the hemicube's
  // proximity error, largest at the room's corners. A gather record reads, wherever its rays
  // land, what the texels there reflect, so each pass shrinks that error by the share of the
  // record's rays that meet erring texels, times rho (slowest at high rho). Measured worst fully
  // covered texel, 3 passes: 0.73% at rho 0.5 and 2.9% at 0.9, against 5.8% and 10.7% without
  // the gather; bounds 3.5% and a third of the error without.
  for (const double rho : {0.5, 0.9}) {
    SCOPED_TRACE("rho = " + std::to_string(rho));
    GltfBuilder b;
    const int m = b.addMaterial({"furnace", glm::dvec3(rho), glm::dvec3(1.0), 2.0});
    b.addMesh(roomBox("room", {0, 0, 0}, {1, 1.5f, 0.8f}, m));
    LightmapSettings ls;
    ls.texelSize = 0.02;
    ls.texelEmitterBudget = INFINITY;
    const Baked gathered = bake(makeScene(b, 0.25), ls);
    ls.gatherRays = 0;
    const Baked plain = bake(makeScene(b, 0.25), ls);
    ASSERT_GT(gathered.maps.gatherRecords, 0u);
    const double truth = 2.0 / (1.0 - rho);
    double worstTruth = 0.0, worstPlain = 0.0;
    for (size_t t = 0; t < gathered.maps.H.size(); ++t) {
      if (gathered.maps.coverage[t] < 1.0f) continue;
      for (int c = 0; c < 3; ++c) {
        worstTruth = std::max(worstTruth, std::abs(gathered.maps.H[t][c] / truth - 1.0));
        worstPlain = std::max(worstPlain, std::abs(plain.maps.H[t][c] / truth - 1.0));
      }
    }
    std::printf(
        "rho %.1f: %llu records, worst texel against E / (1 - rho) %.2e (without the "
        "gather %.2e)\n",
        rho, (unsigned long long)gathered.maps.gatherRecords, worstTruth, worstPlain);
    EXPECT_LT(worstTruth, 0.035);
    EXPECT_LT(worstTruth, worstPlain / 3.0);
  }
}

TEST(Lightmaps, FinalGatherWithoutKeptRaysMakesOnePassAndTheSameTexels) {
  // Where the records' rays would not fit (gatherKeptRayBytes), each record sums its rays as it
  // traces them and the gather makes one pass, saying so. That is the same sum in the same order
  // as a first pass over kept rays, so the texels must be bit-identical to a one-pass gather.
  const std::string src = std::getenv("BAKER_SOURCE_DIR") ? std::getenv("BAKER_SOURCE_DIR") : ".";
  const TestScene scene = loadScene(src + "/data/cornell/cornell_box.gltf", 0.1);
  LightmapSettings ls;
  ls.texelSize = 0.01;
  ls.gatherPasses = 1;
  const Baked kept = bake(scene, ls);
  ls.gatherPasses = 3;
  ls.gatherKeptRayBytes = 1e3;
  const Baked summed = bake(scene, ls);
  ASSERT_GT(kept.maps.gatherRecords, 0u);
  EXPECT_EQ(summed.maps.gatherRecords, kept.maps.gatherRecords);
  bool warned = false;
  for (const std::string& w : summed.maps.warnings)
    warned = warned || w.find("one pass instead of 3") != std::string::npos;
  EXPECT_TRUE(warned);
  ASSERT_EQ(summed.maps.H.size(), kept.maps.H.size());
  size_t differ = 0;
  for (size_t t = 0; t < kept.maps.H.size(); ++t)
    differ += kept.maps.H[t] != summed.maps.H[t] || kept.maps.B[t] != summed.maps.B[t];
  EXPECT_EQ(differ, 0u);
}

TEST(Lightmaps, IndirectLightAtABlockBaseIsTheExposedPartsLight) {
  // A closed-form case for contact: a 2 x 2 x 1 room whose every surface emits E = 1 and
  // reflects nothing, with a 0.6 x 0.6 x 0.4 block (five faces, open below, like the Cornell
  // blocks) standing on the floor. Every visible point sees emitting surfaces over its whole
  // hemisphere, so H = E exactly, right up to the block's base. All emitters are left to the
  // patch solution (budget 0), so texel H is the interpolated patch H alone. The block's edges
  // (x, y = 0.7 and 1.3) cut the 0.2 floor patches exactly in half (the 4 x 4 exposure grid
  // measures that exactly): such a patch received E on its exposed half only, so its H is E / 2.
  // Without dividing by the exposed share the texels beside the block showed 0.72 E; with it,
  // 0.9964 E (bound 0.98). Every floor texel outside the footprint (one texel of margin) and at
  // least one patch from the walls must be E within 3%: measured 2.04%, the hemicube's aliasing
  // and its proximity error next to the walls (at the room's own corners texels read 0.94 E;
  // that is not contact, and is left out here).
  GltfBuilder b;
  const int glow = b.addMaterial({"glow", glm::dvec3(0.0), glm::dvec3(1.0), 1.0});
  b.addMesh(roomBox("room", {0, 0, 0}, {2, 2, 1}, glow));
  MeshSpec block = boxMesh("block", 0.3f, 0.0f, 0.4f, glow);
  // Without its bottom (boxMesh's second face: z = lo, facing down).
  block.indices.erase(block.indices.begin() + 6, block.indices.begin() + 12);
  block.translation = {1.0, 1.0, 0.0};
  b.addMesh(block);
  LightmapSettings ls;
  ls.texelSize = 0.02;
  ls.texelEmitterBudget = 0.0;
  Baked r = bake(makeScene(b, 0.2), ls);
  const SurfaceId floor = [&] {
    for (SurfaceId f = 0; f < r.scene.surfaces.surfaces.size(); ++f)
      if (r.scene.surfaces.surfaces[f].normal.z > 0.9 && r.scene.surfaces.surfaces[f].area > 3.0)
        return f;
    ADD_FAILURE() << "no floor";
    return SurfaceId(0);
  }();
  double worst = 0.0, nearBlockMin = 1e300;
  int checked = 0;
  const double margin = 0.02;
  forEachTexel(r, floor, [&](int i, int j, uint64_t t) {
    if (!(r.maps.coverage[t] >= 1.0f)) return;
    const glm::dvec3 c = texelCentre(r, floor, i, j);
    const double dx = std::abs(c.x - 1.0), dy = std::abs(c.y - 1.0);
    if (dx < 0.3 + margin + 0.01 && dy < 0.3 + margin + 0.01)
      return;  // under the block or its edge texels
    if (std::max(dx, dy) > 0.8)
      return;  // the room's own edges: the hemicube's proximity error, not contact
    ++checked;
    const double h = r.maps.H[t].x;
    worst = std::max(worst, std::abs(h - 1.0));
    if (std::max(dx, dy) < 0.45) nearBlockMin = std::min(nearBlockMin, h);
  });
  std::printf(
      "floor texels checked %d: max |H - E| = %.4f, smallest H within 0.15 of the block %.4f\n",
      checked, worst, nearBlockMin);
  EXPECT_GT(checked, 5000);
  EXPECT_LT(worst, 0.03);
  EXPECT_GT(nearBlockMin, 0.98);
}

// A texel whose sample lies inside a solid (the floor under a block standing on it) is hidden:
// no light lands there. A renderer reads a lightmap bilinearly, so such a texel, left dark,
// darkened the visible floor within a texel of the block's foot (on the Cornell box a probe
// 1.7 mm beside the short block read 23% low). Now it is filled from its visible neighbours.
// Truth: a black floor and block (no interreflection) under a point light on the block's lit
// side, so the floor beside that side gets I cos / r^2, unshadowed. Read a quarter of a texel
// outside the edge, between the last visible texel and the first hidden one: within 2% of the
// inverse-square law (it changes by about 1% per texel there, and the hidden texel holds its
// visible neighbours' mean, from a texel further out: measured 0.74%; left dark, 49.6% off).
TEST(Lightmaps, HiddenTexelsUnderABlockDoNotDarkenTheFloorBesideIt) {
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  b.addMesh(quadXY("floor", {0, 0}, {2, 2}, 0, false, black));
  MeshSpec block = boxMesh("block", 0.3f, 0.0f, 0.4f, black);
  block.indices.erase(block.indices.begin() + 6, block.indices.begin() + 12);  // open below
  block.translation = {1.005, 1.005, 0.0};  // edges between texel centres, not on them
  b.addMesh(block);
  const glm::dvec3 light(-1.0, 1.0, 2.0);
  b.addPointLight("bulb", light, 10.0, {1.0, 1.0, 1.0});
  LightmapSettings ls;
  ls.texelSize = 0.02;
  Baked r = bake(makeScene(b, 0.2), ls);
  EXPECT_GT(r.maps.hiddenTexels, 600u);  // the 0.6 x 0.6 footprint is 900 texels
  const SurfaceId floor = surfaceOfNode(r, "floor");
  const Surface& f = r.scene.surfaces.surfaces[floor];
  const SurfaceLightmap& m = r.maps.surfaces[floor];
  auto bilinear = [&](glm::dvec2 q) {
    const glm::dvec2 t = (q - m.origin) / m.texelSize - 0.5;
    const int i0 = int(std::floor(t.x)), j0 = int(std::floor(t.y));
    const double fx = t.x - i0, fy = t.y - j0;
    auto at = [&](int i, int j) {
      return double(r.maps.H[m.firstTexel + uint64_t(j) * m.width + i].x);
    };
    return (1 - fy) * ((1 - fx) * at(i0, j0) + fx * at(i0 + 1, j0)) +
           fy * ((1 - fx) * at(i0, j0 + 1) + fx * at(i0 + 1, j0 + 1));
  };
  double worst = 0.0;
  for (double y = 0.8; y <= 1.2; y += 0.01) {
    const glm::dvec3 x(0.705 - 0.25 * ls.texelSize, y, 0.0);
    const glm::dvec3 d = light - x;
    const double rr = glm::length(d), expect = 10.0 * (d.z / rr) / (rr * rr);
    worst = std::max(worst, std::abs(bilinear(f.toPlane(x)) - expect) / expect);
  }
  std::printf("floor beside the block: worst %.4f%% off the inverse-square law\n", 100 * worst);
  EXPECT_LT(worst, 0.02);
}

TEST(Lightmaps, ConvexRoomNeedsNoShadowRaysAndGivesTheSameTexels) {
  // Issue 7's rule: in a convex room (six inward walls, the ceiling emitting, a point light
  // inside) no surface can shadow another, so no ray is traced. The texels must equal those of a
  // bake that traces every ray with Embree, exactly: every ray is unblocked, and the sums are the
  // same sums in the same order.
  GltfBuilder b;
  const int grey = b.addMaterial({"grey", glm::dvec3(0.6)});
  const int lamp = b.addMaterial({"lamp", glm::dvec3(0.6), glm::dvec3(1.0), 2.0});
  const float X = 2.0f, Y = 1.5f, Z = 1.0f;
  // Rings listed counter-clockwise seen from outside, reversed so that every wall faces in.
  auto inward = [&](const std::string& name, std::vector<glm::vec3> ring, int mat) {
    std::reverse(ring.begin(), ring.end());
    b.addMesh(fanMesh(name, ring, mat));
  };
  inward("floor", {{0, 0, 0}, {0, Y, 0}, {X, Y, 0}, {X, 0, 0}}, grey);
  inward("ceiling", {{0, 0, Z}, {X, 0, Z}, {X, Y, Z}, {0, Y, Z}}, lamp);
  inward("south", {{0, 0, 0}, {X, 0, 0}, {X, 0, Z}, {0, 0, Z}}, grey);
  inward("north", {{0, Y, 0}, {0, Y, Z}, {X, Y, Z}, {X, Y, 0}}, grey);
  inward("west", {{0, 0, 0}, {0, 0, Z}, {0, Y, Z}, {0, Y, 0}}, grey);
  inward("east", {{X, 0, 0}, {X, Y, 0}, {X, Y, Z}, {X, 0, Z}}, grey);
  b.addPointLight("bulb", {0.7, 0.4, 0.6}, 3.0);
  TestScene scene = makeScene(b, 0.25);
  ASSERT_TRUE(nothingCanShadow(scene.level, scene.surfaces, lightPoints(scene.level), 1e-9));
  LightmapSettings ls;
  ls.texelSize = 0.05;
  Baked r = bake(scene, ls);  // traced with Embree
  // Nothing can be enclosed without an occluder: no shares (every patch wholly exposed).
  const Lightmaps clear = bakeLightmaps(r.scene.level, r.scene.surfaces, r.scene.patches,
                                        r.solution, NoOccluder(), {}, r.split, {}, ls);
  // Traced: every sample point below the ceiling sees the bulb (one ray) and the ceiling's lamp
  // (its outline and centre, five), so there are more rays than samples.
  EXPECT_GT(r.maps.shadowRays, 2 * r.maps.samples);
  EXPECT_EQ(clear.shadowRays, 0u);
  ASSERT_EQ(clear.H.size(), r.maps.H.size());
  for (size_t t = 0; t < clear.H.size(); ++t) ASSERT_EQ(clear.H[t], r.maps.H[t]) << "texel " << t;
  // A box on the floor breaks the rule (its top's plane has the floor behind it).
  MeshSpec box = boxMesh("box", 0.2f, 0.0f, 0.3f, grey);
  box.translation = {1.0, 0.75, 0.0};
  b.addMesh(box);
  const TestScene blocked = makeScene(b, 0.25);
  EXPECT_FALSE(nothingCanShadow(blocked.level, blocked.surfaces, lightPoints(blocked.level), 1e-9));
}

TEST(Lightmaps, EmittersLeftToThePatchSolutionGiveTheSameLightOnAverage) {
  // Issue 7's split: a bright small lamp and a dim 2 x 2 panel over a black floor. With a budget
  // that holds only the lamp, the panel's light comes from the patch solution (hemicube rows,
  // interpolated); with an unlimited one (--simulate-all) from exact per-texel integrals. The
  // floor's mean H must agree within 2% (the hemicube's error on the panel's one-bounce light at
  // res 128 with 0.25 patches is below 1%), and texel by texel within 10%: the interpolation
  // of a light that varies over a patch, and the rows' pixel noise. The floor's corner patches
  // cover about 14 pixels in each of the panel's 64 rotated hemicubes, so each entry is good to
  // about 30% and their mean to about 4%, and the floor's edge texels are extrapolated from the
  // boundary patches by a fitted plane (averaging their cells instead, as interior vertices do,
  // gave 16.7% there): measured 7.4-8.0% worst with seeds 1-3, at the corners (3.4% with
  // unrotated hemicubes, whose errors are coherent and cancel here but made Cornell's floor see
  // its lamp 3% small).
  GltfBuilder b;
  const int black = b.addMaterial({"black", glm::dvec3(0.0)});
  const int bright = b.addMaterial({"bright", glm::dvec3(0.0), glm::dvec3(1.0), 20.0});
  const int dim = b.addMaterial({"dim", glm::dvec3(0.0), glm::dvec3(1.0), 0.5});
  b.addMesh(quadXY("floor", {-2, -2}, {2, 2}, 0, false, black));
  b.addMesh(quadXY("lamp", {-0.1f, -0.1f}, {0.1f, 0.1f}, 1.0f, true, bright));
  b.addMesh(quadXY("panel", {-1, -1}, {1, 1}, 1.5f, true, dim));
  LightmapSettings split, all;
  split.texelSize = all.texelSize = 0.1;
  split.texelEmitterBudget = 12;  // the lamp (1 patch: 4 points + 4 edges) fits, the panel does not
  all.texelEmitterBudget = INFINITY;
  Baked a = bake(makeScene(b, 0.25), split), c = bake(makeScene(b, 0.25), all);
  EXPECT_EQ(a.split.texelEmitterSurfaces, 1u);
  EXPECT_EQ(a.split.patchEmitterSurfaces, 1u);
  EXPECT_EQ(c.split.texelEmitterSurfaces, 2u);
  const SurfaceId floor = surfaceOfNode(a, "floor");
  double sa = 0.0, sc = 0.0, worst = 0.0;
  forEachTexel(a, floor, [&](int, int, uint64_t t) {
    if (a.maps.coverage[t] < 1.0f) return;
    sa += a.maps.H[t].x;
    sc += c.maps.H[t].x;
    EXPECT_NEAR(a.maps.H[t].x, c.maps.H[t].x, 0.1 * c.maps.H[t].x) << "texel " << t;
    worst = std::max(worst, std::abs(a.maps.H[t].x / c.maps.H[t].x - 1.0));
  });
  EXPECT_NEAR(sa, sc, 0.02 * sc);
  RecordProperty("worst_texel_percent", std::to_string(100.0 * worst));  // 3.4 when written
}

// Seams (issue 12): the Cornell box's left wall is two triangles that are not quite coplanar,
// so two surfaces, each with its own patches and texels. Physically the irradiance across their
// shared diagonal is continuous (to the crease's cosine, under 1e-3 here), so any jump there is
// the bake's. Bounds: the median and the 95th percentile of the jump at points a texel apart
// along every shallow shared edge within the issue's texel-error targets (1% and 3%: "agree
// within their own error"); measured 0.32% and 1.8% with the field alone, 0.34-0.40% and
// 1.6-1.8% with the final gather (`baker bake --patch-size 0.044 --seed 1..4`). The largest is
// within 2 mm of the wall's top corner, where the diagonal ends and H changes by 30% over 4 cm,
// and the two sides' bilinear reads fall on texel centres a texel apart: 4.7-4.8% with the
// field alone, 4.1-5.4% over seeds 1-4 with the gather (5.2-11.4% before texels read records
// out to twice their reach). Bound 7%.
// Without the blend across the edge (and the gather off) the median is 2.1% (bound: above
// 1.5%), which shows the measure sees the seam the preview showed.
TEST(Lightmaps, NoSeamAcrossTheCornellBoxLeftWallsDiagonal) {
  const std::string src = std::getenv("BAKER_SOURCE_DIR") ? std::getenv("BAKER_SOURCE_DIR") : ".";
  const TestScene scene = loadScene(src + "/data/cornell/cornell_box.gltf", 0.044);
  const std::vector<SmoothEdge> edges = smoothSharedEdges(scene.level, scene.surfaces);
  bool diagonal = false;
  for (const SmoothEdge& e : edges) {
    const Level& L = scene.level;
    diagonal = diagonal || (L.nodes[scene.surfaces.surfaces[e.a].node].name == "left_wall" &&
                            L.nodes[scene.surfaces.surfaces[e.b].node].name == "left_wall");
  }
  ASSERT_TRUE(diagonal) << "the left wall's two surfaces share no edge found";

  LightmapSettings ls;
  const Baked blended = bake(scene, ls);
  const SeamStats& s = blended.maps.seams;
  EXPECT_EQ(s.edges, edges.size());
  EXPECT_GT(s.points, 100u);
  EXPECT_LE(s.medianJump, 0.01);
  EXPECT_LE(s.p95Jump, 0.03);
  EXPECT_LE(s.maxJump, 0.07);

  std::printf("jump across shallow shared edges: median %.2f%%, p95 %.2f%%, max %.2f%%\n",
              100 * s.medianJump, 100 * s.p95Jump, 100 * s.maxJump);

  // The field alone, unblended (the final gather off too: its rays read both sides' texels,
  // which narrows the seam to a median of 1.2%).
  ls.blendSmoothEdges = false;
  ls.gatherRays = 0;
  const Baked separate = bake(scene, ls);
  EXPECT_GT(separate.maps.seams.medianJump, 0.015);
}

namespace {

// The Cornell box's worst texel probes against the path tracer (`baker sweep --reference
// pathtrace`): the short block's shadowed face 1.65 cm and 14.85 cm above the floor, its side
// 1.65 cm above it, the left wall 2.5 cm above it. Per probe, |texel - truth| / truth for each
// bake, the lightmap read as a renderer reads it (bilinear over texel centres, channels summed);
// the path tracer's standard error there is about 1% (65536 paths per probe).
std::vector<std::vector<double>> cornellContactErrors(const std::vector<const BakeResult*>& bakes,
                                                      double maxReflectance) {
  struct Probe {
    const char* node;
    glm::dvec3 x;
  };
  const Probe probes[] = {
      {"short_block", {0.242, 0.0165, 0.0993}}, {"short_block", {0.21, 0.0165, 0.0895}},
      {"short_block", {0.178, 0.0165, 0.0797}}, {"short_block", {0.274, 0.1485, 0.1091}},
      {"short_block", {0.0964, 0.0165, 0.177}}, {"left_wall", {0.5513, 0.0249, 0.3049}}};
  const BakeResult& first = *bakes.front();
  const Surfaces& S = first.scene.surfaces;
  std::vector<SurfaceId> on;
  std::vector<ReferencePoint> points;
  for (const Probe& p : probes) {
    // The node's surface whose plane the point lies on.
    SurfaceId best = 0;
    double nearest = INFINITY;
    for (SurfaceId k = 0; k < S.surfaces.size(); ++k) {
      const Surface& f = S.surfaces[k];
      if (first.scene.level.nodes[f.node].name != p.node) continue;
      const double d = std::abs(glm::dot(f.normal, p.x) - f.offset);
      if (d < nearest) nearest = d, best = k;
    }
    EXPECT_LT(nearest, 1e-4) << p.node;
    on.push_back(best);
    points.push_back({p.x, S.surfaces[best].normal});
  }
  const PathTracer tracer(first.scene.level, maxReflectance);
  const std::vector<Estimate> truth = tracer.tracePoints(points, 65536, 1, 0);
  auto texel = [&](const Lightmaps& m, SurfaceId k, glm::dvec2 q) {
    const SurfaceLightmap& l = m.surfaces[k];
    const glm::dvec2 t = (q - l.origin) / l.texelSize - 0.5;
    const int i0 = std::clamp(int(std::floor(t.x)), 0, l.width - 2),
              j0 = std::clamp(int(std::floor(t.y)), 0, l.height - 2);
    const double fx = std::clamp(t.x - i0, 0.0, 1.0), fy = std::clamp(t.y - j0, 0.0, 1.0);
    auto at = [&](int i, int j) {
      const glm::vec3 h = m.H[l.firstTexel + uint64_t(j) * l.width + i];
      return double(h.x) + h.y + h.z;
    };
    return (1 - fy) * ((1 - fx) * at(i0, j0) + fx * at(i0 + 1, j0)) +
           fy * ((1 - fx) * at(i0, j0 + 1) + fx * at(i0 + 1, j0 + 1));
  };
  std::vector<std::vector<double>> errors(bakes.size());
  for (size_t k = 0; k < points.size(); ++k) {
    const double ref = truth[k].mean.x + truth[k].mean.y + truth[k].mean.z;
    const glm::dvec2 q = S.surfaces[on[k]].toPlane(points[k].position);
    std::printf("%s at [%.4f, %.4f, %.4f]: path tracer %.4f (se %.2f%%)", probes[k].node,
                points[k].position.x, points[k].position.y, points[k].position.z, ref,
                100 * glm::length(truth[k].stderr_) / ref);
    for (size_t b = 0; b < bakes.size(); ++b) {
      const double v = texel(bakes[b]->maps, on[k], q);
      errors[b].push_back(std::abs(v - ref) / ref);
      std::printf(", %+.1f%%", 100 * (v - ref) / ref);
    }
    std::printf("\n");
  }
  return errors;
}

double meanOf(const std::vector<double>& v) {
  double sum = 0.0;
  for (double x : v) sum += x;
  return sum / double(v.size());
}

}  // namespace

TEST(Lightmaps, RefinementAndTheFinalGatherBringContactTexelsCloserToThePathTracer) {
  // Two ways to correct these texels, each against the bake with neither. Unrefined and
  // ungathered they are 7-41% off (the floor patches in front, half in the block's shadow, carry
  // one radiosity each; the face's bottom patches one irradiance).
  // - Error-driven refinement (patch/refine.h), the gather off: split where the indirect light
  //   jumps, 1-5%.
  // - The final gather (lightmap/gather.cpp), unrefined: records near the contact read the
  //   texels' own light where their rays land (the floor's shadow at texel resolution), where
  //   the field had one value per patch. Measured mean 19.7% -> 7.6%. Texels read each record
  //   out to twice its reach (gather.cpp kInterpolationReach: at its reach alone records' noise
  //   showed as stripes), which blurs these steepest probes: 5.1% at the reach alone.
  // Bounds: refined mean under 6% and under 0.35 of the uncorrected, gathered under 9% and
  // under half; room for the path tracer's 1% and the hemicube's rotation noise at res 64.
  BakeSettings s;
  s.level = std::string(std::getenv("BAKER_SOURCE_DIR")) + "/data/cornell/cornell_box.gltf";
  s.formFactors.resolution = 64;
  s.lightmap.gatherRays = 0;
  const BakeResult plain = runBakePipeline(s, RunContext{});
  s.refinement.passes = 1;
  const BakeResult refined = runBakePipeline(s, RunContext{});
  ASSERT_GT(refined.plan.refinement.cellsRefined, 0u);
  ASSERT_GT(refined.scene.patches.size(), plain.scene.patches.size());
  s.refinement.passes = 0;
  s.lightmap.gatherRays = LightmapSettings{}.gatherRays;
  const BakeResult gathered = runBakePipeline(s, RunContext{});
  EXPECT_EQ(plain.maps.gatherRecords, 0u);
  ASSERT_GT(gathered.maps.gatherRecords, 0u);
  EXPECT_EQ(gathered.maps.gatherRays,
            gathered.maps.gatherRecords * uint64_t(gathered.maps.gatherRaysPerRecord));
  const auto errors = cornellContactErrors({&plain, &refined, &gathered}, s.patch.maxReflectance);
  const double before = meanOf(errors[0]);
  std::printf(
      "mean error %.2f%%; refined %.2f%% (%zu -> %zu patches); gathered %.2f%% (%llu "
      "records)\n",
      100 * before, 100 * meanOf(errors[1]), plain.scene.patches.size(),
      refined.scene.patches.size(), 100 * meanOf(errors[2]),
      (unsigned long long)gathered.maps.gatherRecords);
  EXPECT_LT(meanOf(errors[1]), 0.06);
  EXPECT_LT(meanOf(errors[1]), 0.35 * before);
  EXPECT_LT(meanOf(errors[2]), 0.09);
  EXPECT_LT(meanOf(errors[2]), 0.5 * before);
}
