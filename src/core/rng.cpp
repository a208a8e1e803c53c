#include "smoe/core/rng.h"

#include <cmath>

namespace smoe {

double Rng::Normal() {
  // Box-Muller (1958); u1 in (0, 1] so the log is finite.
  const double u1 = 1.0 - UniformDouble();
  const double u2 = UniformDouble();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * 3.14159265358979323846 * u2);
}

}  // namespace smoe
