#pragma once
/// Seeded random numbers that give the same stream on every platform and thread count.
/// PCG32 (O'Neill 2014, "PCG: A Family of Simple Fast Space-Efficient Statistically Good
/// Algorithms for Random Number Generation"), XSH-RR output; streams derive from
/// (seed, purpose, index) via SplitMix64 so no state is shared between threads.
#include <cstdint>

namespace smoe {

/// SplitMix64 finaliser (Steele et al. 2014): a bijective 64-bit mix.
inline uint64_t Mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

/// Hash of several integers into one seed.
inline uint64_t SeedFrom(uint64_t a, uint64_t b = 0, uint64_t c = 0, uint64_t d = 0) {
  return Mix64(Mix64(Mix64(Mix64(a) ^ b) ^ c) ^ d);
}

class Rng {
 public:
  explicit Rng(uint64_t seed = 0, uint64_t stream = 0) {
    inc_ = (Mix64(stream) << 1u) | 1u;
    state_ = 0;
    Next();
    state_ += Mix64(seed);
    Next();
  }
  uint32_t Next() {
    uint64_t old = state_;
    state_ = old * 6364136223846793005ULL + inc_;
    uint32_t xorshifted = static_cast<uint32_t>(((old >> 18u) ^ old) >> 27u);
    uint32_t rot = static_cast<uint32_t>(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }
  /// Uniform in [0, 1), 24 bits of precision (exactly representable floats).
  float Uniform() { return static_cast<float>(Next() >> 8) * (1.0f / 16777216.0f); }
  /// Uniform in [0, 1) with 53 bits.
  double UniformDouble() {
    uint64_t v = (static_cast<uint64_t>(Next()) << 21) ^ (Next() >> 11);
    return static_cast<double>(v & ((1ULL << 53) - 1)) * (1.0 / 9007199254740992.0);
  }
  /// Uniform integer in [0, n), n > 0 (Lemire's unbiased method).
  uint32_t UniformInt(uint32_t n) {
    uint64_t m = static_cast<uint64_t>(Next()) * n;
    uint32_t l = static_cast<uint32_t>(m);
    if (l < n) {
      uint32_t t = (0u - n) % n;
      while (l < t) { m = static_cast<uint64_t>(Next()) * n; l = static_cast<uint32_t>(m); }
    }
    return static_cast<uint32_t>(m >> 32);
  }
  /// Standard normal (Box-Muller; deterministic, no cached second value).
  double Normal();

 private:
  uint64_t state_ = 0, inc_ = 1;
};

}  // namespace smoe
