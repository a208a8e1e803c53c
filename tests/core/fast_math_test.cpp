#include "smoe/core/fast_math.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "smoe/core/rng.h"

namespace smoe {
namespace {

// FastExp's relative error against the double exp over its whole unclamped range, and its clamp.
TEST(FastMath, FastExpIsAccurateAndNeverOverflows) {
  double worst = 0;
  for (int i = 0; i <= 200000; ++i) {
    const float x = -87.f + 175.f * static_cast<float>(i) / 200000.f;
    const double want = std::exp(double(x));
    worst = std::max(worst, std::abs(double(FastExp(x)) - want) / want);
  }
  EXPECT_LT(worst, 3e-7);
  EXPECT_EQ(FastExp(0.f), 1.f);  // the accumulators rely on the largest kernel adding exactly 1
  EXPECT_GT(FastExp(-std::numeric_limits<float>::infinity()), 0.f);
  EXPECT_TRUE(std::isfinite(FastExp(1000.f)));
  EXPECT_GE(FastExp(-1000.f), std::numeric_limits<float>::min());  // never a denormal
}

// The vector form (GCC vectors of 16 lanes, as the renderer's leaf scan uses) gives every lane
// exactly FastExp of that lane, also for clamped and infinite inputs.
// (GCC warns that 64-byte vectors change the call ABI without AVX-512; FastExpLanes is always
// inlined, so no call ever passes one.)
#pragma GCC diagnostic ignored "-Wpsabi"
TEST(FastMath, FastExpLanesEqualsFastExpInEveryLane) {
  typedef float F16 __attribute__((vector_size(64)));
  typedef int32_t I16 __attribute__((vector_size(64)));
  Rng rng(5);
  for (int trial = 0; trial < 2000; ++trial) {
    F16 x;
    for (int l = 0; l < 16; ++l) x[l] = static_cast<float>(-120.0 + 240.0 * rng.UniformDouble());
    if (trial == 0) x[3] = -std::numeric_limits<float>::infinity(), x[4] = 0.f, x[5] = 88.f;
    const F16 y = FastExpLanes<F16, I16>(x);
    for (int l = 0; l < 16; ++l) ASSERT_EQ(y[l], FastExp(x[l])) << "x = " << x[l];
  }
}

// LogLowerBound never exceeds log x and stays within its stated 0.06 nats, over every binade of
// the positive normal floats (random mantissas) and at the binade edges.
TEST(FastMath, LogLowerBoundIsALowerBoundWithinItsGap) {
  Rng rng(3);
  int checked = 0;
  double worstGap = 0;
  for (int e = -126; e <= 127; ++e)
    for (int t = 0; t < 400; ++t) {
      const double m = t == 0 ? 1.0 : t == 1 ? std::nextafter(2.0, 1.0) : 1.0 + rng.UniformDouble();
      const float x = static_cast<float>(std::ldexp(m, e));
      if (!(x >= std::numeric_limits<float>::min()) || !std::isfinite(x)) continue;
      const double lx = std::log(double(x));
      const double lb = LogLowerBound(x);
      ASSERT_LE(lb, lx) << "x = " << x;
      worstGap = std::max(worstGap, lx - lb);
      ++checked;
    }
  EXPECT_GT(checked, 100000);
  EXPECT_LT(worstGap, 0.0598 + 3e-5);
  EXPECT_GT(worstGap, 0.05);  // the gap is real: the test would catch a bound that is too loose or too tight
}

}  // namespace
}  // namespace smoe
