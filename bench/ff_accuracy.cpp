// Prints the docs' accuracy-versus-time tables as Markdown: node form-factor error against the
// closed forms (parallel and perpendicular unit squares) and time per hemicube, for resolutions
// 32 to 1024, with and without rotation and 2 x 2 sub-sampling, software and OSMesa, and the
// ray-cast method at several sample counts; then the furnished room, where the ray-cast method
// at 8 x 8 points is the reference. Usage: ff_accuracy [--quick]
#include <chrono>
#include <cstdio>
#include <cstring>

#include "scenes.h"

using namespace baker;
using namespace baker::test;

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

struct Case {
  const char* name;
  TestScene scene;
  double exact;
};

void row(const Case& c, FormFactorSettings fs, const char* label) {
  const double t0 = now();
  auto F = nodeFormFactors(c.scene, fs, 1);  // one thread: ms per hemicube
  const double dt = now() - t0;
  const double perHemicube = dt / double(c.scene.patches.size()) * 1e3;
  std::printf("| %s | %s | %d | %s | %d | %.6f | %+.2e | %.3f | %.3f |\n", c.name, label,
              fs.resolution, fs.rotate ? "yes" : "no", fs.samples, F[0][1], F[0][1] - c.exact,
              perHemicube, dt);
}

}  // namespace

int main(int argc, char** argv) {
  const bool quick = argc > 1 && std::strcmp(argv[1], "--quick") == 0;
  GltfBuilder par, perp;
  par.addMesh(quadXY("bottom", {0, 0}, {1, 1}, 0, false, -1));
  par.addMesh(quadXY("top", {0, 0}, {1, 1}, 1, true, -1));
  perp.addMesh(quadXY("floor", {0, 0}, {1, 1}, 0, false, -1));
  perp.addMesh(fanMesh("wall", {{0, 0, 0}, {0, 1, 0}, {0, 1, 1}, {0, 0, 1}}));
  std::vector<Case> cases;
  cases.push_back({"parallel, d = 1", makeScene(par, 0.125), ffParallelRectangles(1, 1, 1)});
  cases.push_back({"perpendicular", makeScene(perp, 0.125), ffPerpendicularRectangles(1, 1, 1)});
  std::printf("Unit squares, 8 x 8 patches each; F to the other square; time on one core.\n\n");
  std::printf("| case | method | res | rotate | samples | F | error | ms / hemicube | total s |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|\n");
  const std::vector<int> resolutions =
      quick ? std::vector<int>{32, 256} : std::vector<int>{32, 64, 128, 256, 512, 1024};
  for (const Case& c : cases) {
    for (int res : resolutions)
      for (bool rot : {false, true})
        for (int samples : {1, 4}) {
          FormFactorSettings fs;
          fs.resolution = res;
          fs.rotate = rot;
          fs.samples = samples;
          row(c, fs, "software");
          if (!rot && samples == 1) {
            fs.method = FormFactorMethod::OSMesa;
            row(c, fs, "osmesa");
          }
        }
    for (int samples : {1, 4, 16, 64}) {
      FormFactorSettings fs;
      fs.method = FormFactorMethod::Raycast;
      fs.samples = samples;
      row(c, fs, "raycast");
    }
  }

  // The furnished room: node-level F from the floor (node 0 is the room; compare the whole
  // matrix against ray casting with 8 x 8 points per patch, the slow reference).
  TestScene room = makeScene(furnishedRoom(2), 1.0);
  FormFactorSettings ref;
  ref.method = FormFactorMethod::Raycast;
  ref.samples = quick ? 4 : 16;
  const double t0 = now();
  auto R = nodeFormFactors(room, ref);
  const double refTime = now() - t0;
  std::printf(
      "\nFurnished room (2 x 2 boxes, %zu patches): largest node-matrix difference from ray "
      "casting "
      "with %d points per patch (%.1f s).\n\n",
      room.patches.size(), ref.samples, refTime);
  std::printf(
      "| method | res | rotate | samples | max abs diff | ms / hemicube | total s "
      "|\n|---|---|---|---|---|---|---|\n");
  for (int res : resolutions)
    for (int samples : {1, 4}) {
      FormFactorSettings fs;
      fs.resolution = res;
      fs.samples = samples;
      const double t1 = now();
      auto F = nodeFormFactors(room, fs, 1);
      const double dt = now() - t1;
      double worst = 0;
      for (size_t I = 0; I < F.size(); ++I)
        for (size_t J = 0; J < F.size(); ++J) worst = std::max(worst, std::abs(F[I][J] - R[I][J]));
      std::printf("| software | %d | no | %d | %.2e | %.3f | %.3f |\n", res, samples, worst,
                  dt / room.patches.size() * 1e3, dt);
    }
  return 0;
}
