// Hemicubes per second (one core) on the furnished room at about 1k and 20k patches, software
// and OSMesa, at resolutions 64 to 512. The target: res 256 over 20k patches in < 5 ms.
#include <benchmark/benchmark.h>

#include <map>

#include "scenes.h"

using namespace baker;
using namespace baker::test;

namespace {

const TestScene& scene(double patchSize) {
  static std::map<double, TestScene> cache;
  auto it = cache.find(patchSize);
  if (it == cache.end()) it = cache.emplace(patchSize, makeScene(furnishedRoom(), patchSize)).first;
  return it->second;
}

void hemicube(benchmark::State& state, FormFactorMethod method, double patchSize) {
  const TestScene& s = scene(patchSize);
  FormFactorSettings fs;
  fs.method = method;
  fs.resolution = int(state.range(0));
  auto engine = makeFormFactorEngine(s.patches, fs, s.level.size(), 1);
  FormFactorRow row;
  PatchId i = 0;
  for (auto _ : state) {
    engine->row(i, 0, &row);
    benchmark::DoNotOptimize(row.data());
    i = PatchId((i + 7919) % s.patches.size());  // a spread of patches, not one
  }
  state.counters["patches"] = double(s.patches.size());
  state.counters["hemicubes/s"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}

}  // namespace

// Software hemicube at 64, 128, 256, 512 pixels; OSMesa at 64 and 256; each on the 1k- and
// 20k-patch furnished rooms (patch sizes 0.6 and 0.14).
int main(int argc, char** argv) {
  struct Series {
    const char* name;
    FormFactorMethod method;
    double patchSize;
    std::vector<int64_t> resolutions;
  };
  const Series series[] = {{"software_1k", FormFactorMethod::Hemicube, 0.6, {64, 128, 256, 512}},
                           {"software_20k", FormFactorMethod::Hemicube, 0.14, {64, 128, 256, 512}},
                           {"osmesa_1k", FormFactorMethod::OSMesa, 0.6, {64, 256}},
                           {"osmesa_20k", FormFactorMethod::OSMesa, 0.14, {64, 256}}};
  for (const Series& s : series) {
    auto* b = benchmark::RegisterBenchmark((std::string("hemicube/") + s.name).c_str(), hemicube,
                                           s.method, s.patchSize);
    for (int64_t res : s.resolutions) b->Arg(res);
    b->Unit(benchmark::kMillisecond);
  }
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
