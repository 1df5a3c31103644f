// Counter-based random numbers: the numbers a sample draws depend on (seed, stream, index) only,
// never on the thread that draws them, so results do not change with the thread count.
#pragma once
#include <cstdint>

namespace baker {

// splitmix64 (Steele, Lea and Flood 2014): the state is a hash of the seed, the stream and the
// sample's index; each next() steps and hashes it.
struct Rng {
  uint64_t s;
  static uint64_t mix(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  Rng(uint64_t seed, uint64_t stream, uint64_t index)
      : s(mix(mix(mix(seed) ^ (stream * 0xD1B54A32D192ED03ull)) ^ index)) {}
  double next() {
    s += 0x9E3779B97F4A7C15ull;
    return double(mix(s) >> 11) * 0x1.0p-53;  // [0, 1)
  }
};

}  // namespace baker
