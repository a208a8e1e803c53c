#pragma once
/// Float exp and log helpers for the renderer's inner loops: branch free (so loops over points
/// vectorise), no libm calls, with their error bounds stated (tests/core/fast_math_test.cpp).
#include <cstdint>
#include <type_traits>

namespace smoe {

/// exp(x) for float, branch free so loops over points vectorise. Cody-Waite range reduction
/// x = n ln2 + r, |r| <= ln2 / 2, and the minimax polynomial of the Cephes library's expf
/// (S. L. Moshier, Cephes Math Library 2.2, expf.c): e^r = 1 + r + r^2 P(r), relative error about
/// 1e-7 (2 ulp). Inputs are clamped to [-87, 88], so anything below -87 (also -inf) gives
/// e^-87 = 1.6e-38 instead of 0: never a denormal, infinity or NaN. Rounding to the nearest
/// integer uses the 1.5 * 2^23 trick so the function has no branch and loops over it vectorise.
///
/// FastExpLanes is the same function for float and for GCC vector types (float lanes F with
/// int lanes I of the same width): the same operations in the same order, so every lane equals
/// FastExp of that lane. FastExp is FastExpLanes<float, int32_t>. Always inlined: a call with
/// vector arguments from a target clone (avx512f, avx2) would pass them in another ABI (what
/// -Wpsabi warns about; never called, so silenced here).
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpsabi"
template <typename F, typename I>
__attribute__((always_inline)) inline F FastExpLanes(F x) {
  const F lo = F{} + -87.0f, hi = F{} + 88.0f;
  x = x < lo ? lo : x;
  x = x > hi ? hi : x;
  const F t = x * 1.44269504088896341f;
  const F fn = (t + 12582912.0f) - 12582912.0f;
  I n;
  if constexpr (std::is_arithmetic_v<F>) n = static_cast<I>(fn);
  else n = __builtin_convertvector(fn, I);
  F r = x - fn * 0.693359375f;
  r = r - fn * -2.12194440e-4f;
  const F r2 = r * r;
  F p = F{} + 1.9875691500E-4f;
  p = p * r + 1.3981999507E-3f;
  p = p * r + 8.3334519073E-3f;
  p = p * r + 4.1665795894E-2f;
  p = p * r + 1.6666665459E-1f;
  p = p * r + 5.0000001201E-1f;
  const F er = p * r2 + r + 1.0f;
  const I bits = (n + 127) << 23;
  return er * __builtin_bit_cast(F, bits);
}
#pragma GCC diagnostic pop
inline float FastExp(float x) { return FastExpLanes<float, int32_t>(x); }

/// A lower bound of log x for positive normal floats without a libm call: with x = 2^e (1 + f),
/// f in [0, 1), log2(1 + f) >= f (log2 is concave and equal at both ends), so
/// log x >= (e + f) ln 2 = (bits(x) / 2^23 - 127) ln 2. The float rounding of the bits'
/// conversion (at most 64 units, 5e-6 nats) and of the arithmetic (below 1e-5 nats) is covered
/// by the 3e-5 subtracted. At most ln 2 max_f (log2(1 + f) - f) = 0.0597 nats (+3e-5) below log x.
inline float LogLowerBound(float x) {
  const int32_t bits = __builtin_bit_cast(int32_t, x);
  return (static_cast<float>(bits) * (1.f / 8388608.f) - 127.f) * 0.693147180559945f - 3e-5f;
}

}  // namespace smoe
