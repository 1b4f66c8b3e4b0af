#include "scan/json_file.h"

#include <iomanip>
#include <ostream>

namespace srf {

void WriteJsonAtomic(const fs::path& path, const nlohmann::json& json, int indent) {
  WriteStreamAtomic(path, [&](std::ostream& o) {
    // operator<< with a width serializes as dump(width); without one, compactly, as dump().
    if (indent > 0) o << std::setw(indent);
    o << json << '\n';
  });
}

}  // namespace srf
