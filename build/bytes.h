#pragma once
// Fixed-size values at arbitrary byte offsets of the build stage's binary files (the reflectance
// file, the compression shards' view parts): memcpy, so unaligned offsets are defined behaviour.
// Both formats are little-endian (docs/FORMATS.md), as every machine this builds on.

#include <cstring>

namespace srf::build {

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

}  // namespace srf::build
