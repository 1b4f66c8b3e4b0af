#pragma once
// A file name's extension as the formats are chosen by: lower case, with its dot (".exr"), or ""
// when there is none. "O.JPEG" and "o.jpeg" name one format.

#include <algorithm>
#include <cctype>
#include <string>

#include "core/fs.h"

namespace srf {

inline std::string LowerExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

}  // namespace srf
