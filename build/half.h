#pragma once
// IEEE 754 binary16 ("half") conversion for the stored PCA data (build/pca.h).
//
// Encoding rounds to nearest, ties to even, like a hardware conversion; values beyond half's
// largest finite value 65504 become infinity, which the compressor never produces because it
// stores only unit-range data (components, lamp coefficients, mean over its block scale).
// Decoding goes through a 65536-entry table built once, so a lookup is one load (no F16C needed).

#include <bit>
#include <cstdint>

namespace srf::build {

inline uint16_t FloatToHalf(float f) {
  const uint32_t x = std::bit_cast<uint32_t>(f);
  const uint32_t sign = (x >> 16) & 0x8000u;
  const uint32_t abs = x & 0x7fffffffu;
  if (abs >= 0x7f800000u) return uint16_t(sign | (abs > 0x7f800000u ? 0x7e00u : 0x7c00u));
  // 65520 = 0x477ff000 is halfway between 65504 and the next power of two; ties to even -> inf.
  if (abs >= 0x477ff000u) return uint16_t(sign | 0x7c00u);
  if (abs < 0x38800000u) {  // below 2^-14: a subnormal half, in units of 2^-24
    if (abs < 0x33000000u) return uint16_t(sign);  // at most 2^-25: rounds to zero
    const uint32_t e = abs >> 23;
    const uint32_t m = (abs & 0x7fffffu) | 0x800000u;
    const uint32_t shift = 126u - e;  // 14..24
    uint32_t q = m >> shift;
    const uint32_t rem = m & ((1u << shift) - 1u), half_ulp = 1u << (shift - 1u);
    if (rem > half_ulp || (rem == half_ulp && (q & 1u))) ++q;
    return uint16_t(sign | q);
  }
  // Normal: rebias the exponent (127 -> 15) and round 23 mantissa bits to 10; a carry out of the
  // mantissa correctly bumps the exponent.
  const uint32_t h = abs - (112u << 23);
  return uint16_t(sign | ((h + 0xfffu + ((h >> 13) & 1u)) >> 13));
}

// Exact widening conversion.
float HalfToFloatExact(uint16_t h);

// The decode table: HalfToFloat(h) == HalfToFloatExact(h) for every h.
const float* HalfTable();
inline float HalfToFloat(uint16_t h) { return HalfTable()[h]; }

}  // namespace srf::build
