#pragma once
// A JSON document written to a file atomically without its text in memory: serialized straight
// into the temporary file (core/fs.h WriteStreamAtomic), then renamed. The bytes
// are those of dump() followed by a newline. A manifest of a paper-count scan was 17 MB of text
// in scan.json version 1 (5.9 MB in version 2): dump() into a string held up to three times that
// while the string grew, the largest allocation of an up-to-date stage.

#include <nlohmann/json.hpp>

#include "core/fs.h"

namespace srf {

// json.dump(indent) + "\n" for indent > 0, json.dump() + "\n" otherwise; RuntimeError when the
// disk refuses it.
void WriteJsonAtomic(const fs::path& path, const nlohmann::json& json, int indent);

}  // namespace srf
