// Deterministic random numbers: SplitMix64 with our own distributions, so that houses and
// episodes are identical on every machine and standard library (std:: distributions are not).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "common/splitmix64.h"

namespace edgevln::sim {

// One SplitMix64 round: a good 64-bit mixer for deriving independent seeds.
inline uint64_t mix64(uint64_t x) {
  return splitmix64(&x);
}

// Seed for a sub-stream (a house, an episode) from a parent seed and a tag.
inline uint64_t derive_seed(uint64_t parent, uint64_t tag) {
  return mix64(mix64(parent) ^ (tag * 0xD1B54A32D192ED03ull));
}

class Rng {
 public:
  explicit Rng(uint64_t seed) : state_(seed) {}

  uint64_t next_u64() { return splitmix64(&state_); }
  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next_u64() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Uniform integer in [lo, hi] (inclusive); the modulo bias is negligible for small ranges.
  int uniform_int(int lo, int hi) {
    const uint64_t span = static_cast<uint64_t>(static_cast<int64_t>(hi) - lo + 1);
    return static_cast<int>(lo + static_cast<int64_t>(next_u64() % span));
  }
  bool chance(double p) { return uniform() < p; }
  template <class T>
  const T& pick(const std::vector<T>& items) {
    return items[static_cast<size_t>(uniform_int(0, static_cast<int>(items.size()) - 1))];
  }
  template <class T>
  void shuffle(std::vector<T>& items) {
    for (size_t i = items.size(); i > 1; --i) {
      const size_t j = static_cast<size_t>(next_u64() % i);
      std::swap(items[i - 1], items[j]);
    }
  }

 private:
  uint64_t state_;
};

}  // namespace edgevln::sim
