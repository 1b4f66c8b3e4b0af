#pragma once
// CRC-32 (ISO-HDLC / zlib: reflected polynomial 0xEDB88320, initial value and final xor
// 0xFFFFFFFF; CRC-32("123456789") = 0xCBF43926), the per-chunk checksum of the reflectance file,
// computed by zlib's crc32_z. It detects every single-bit flip and every burst of up to 32 bits,
// and runs at memory speed, so verifying a view chunk before use costs little next to decoding
// it. The scan manifest's SHA-256 (core/fs.h) covers the file as a whole.

#include <cstddef>
#include <cstdint>

#include <zlib.h>

namespace srf {

// Continues a CRC: Crc32(b, Crc32(a)) == Crc32(a followed by b). Start with crc = 0.
inline uint32_t Crc32(const void* data, size_t size, uint32_t crc = 0) {
  return static_cast<uint32_t>(crc32_z(crc, static_cast<const Bytef*>(data), size));
}

}  // namespace srf
