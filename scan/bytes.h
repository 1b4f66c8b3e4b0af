#pragma once
// Fixed-size values at arbitrary byte offsets of the scan's binary files (the reflectance file,
// the build stage's compression shards' view parts): memcpy, so unaligned offsets are defined
// behaviour. Both formats are little-endian (docs/FORMATS.md), as every machine this builds on.

#include <cstring>

namespace srf {

template <typename T>
T LoadBytes(const void* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

template <typename T>
void StoreBytes(void* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

}  // namespace srf
