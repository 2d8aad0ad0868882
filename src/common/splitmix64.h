// SplitMix64: the project's one random-number step, so seeds give the same numbers on every
// machine and standard library (std:: distributions do not).
#pragma once

#include <cstdint>

namespace edgevln {

inline uint64_t splitmix64(uint64_t* state) {
  uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace edgevln
