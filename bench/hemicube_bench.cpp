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

// Resolutions 64, 128, 256, 512 for the software hemicube; 64 and 256 for OSMesa.
BENCHMARK_CAPTURE(hemicube, software_1k, FormFactorMethod::Hemicube, 0.6)
    ->RangeMultiplier(2)
    ->Range(64, 512)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(hemicube, software_20k, FormFactorMethod::Hemicube, 0.14)
    ->RangeMultiplier(2)
    ->Range(64, 512)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(hemicube, osmesa_1k, FormFactorMethod::OSMesa, 0.6)
    ->RangeMultiplier(4)
    ->Range(64, 256)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(hemicube, osmesa_20k, FormFactorMethod::OSMesa, 0.14)
    ->RangeMultiplier(4)
    ->Range(64, 256)
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
