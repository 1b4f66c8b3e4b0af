#include "build/half.h"

#include <cmath>
#include <limits>
#include <vector>

namespace srf::build {

float HalfToFloatExact(uint16_t h) {
  const float sign = (h & 0x8000u) ? -1.f : 1.f;
  const int e = (h >> 10) & 0x1f;
  const int m = h & 0x3ff;
  if (e == 0) return sign * std::ldexp(float(m), -24);
  if (e == 31)
    return m ? std::numeric_limits<float>::quiet_NaN()
             : sign * std::numeric_limits<float>::infinity();
  return sign * std::ldexp(float(1024 + m), e - 25);
}

const float* HalfTable() {
  static const std::vector<float> table = [] {
    std::vector<float> t(65536);
    for (uint32_t h = 0; h < 65536; ++h) t[h] = HalfToFloatExact(uint16_t(h));
    return t;
  }();
  return table.data();
}

}  // namespace srf::build
