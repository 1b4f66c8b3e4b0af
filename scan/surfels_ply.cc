#include "scan/surfels_ply.h"

#include <cstring>
#include <map>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"

namespace srf {

namespace {

// Our properties, in the order the writer puts them.
struct Property {
  const char* name;
  const char* type;  // "float" or "uchar"
};
constexpr Property kProperties[] = {{"x", "float"},      {"y", "float"},     {"z", "float"},
                                    {"nx", "float"},     {"ny", "float"},    {"nz", "float"},
                                    {"red", "uchar"},    {"green", "uchar"}, {"blue", "uchar"},
                                    {"radius", "float"}, {"mrp_x", "float"}, {"mrp_y", "float"},
                                    {"mrp_z", "float"}};

int TypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32")
    return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

}  // namespace

void WriteSurfelsPly(const fs::path& path, const SurfelSet& s) {
  if (const std::string problem = s.Check(); !problem.empty())
    throw InputError(path.string(), "surfels", "expected valid surfels: " + problem);
  std::string out = fmt::format(
      "ply\nformat binary_little_endian 1.0\ncomment srfkit surfels (docs/FORMATS.md)\n"
      "element vertex {}\n",
      s.size());
  for (const Property& p : kProperties) out += fmt::format("property {} {}\n", p.type, p.name);
  out += "end_header\n";
  const size_t header = out.size();
  constexpr size_t kRecord = 10 * 4 + 3;
  out.resize(header + kRecord * size_t(s.size()));
  char* w = out.data() + header;
  auto put = [&w](float f) {
    std::memcpy(w, &f, 4);
    w += 4;
  };
  for (int64_t i = 0; i < s.size(); ++i) {
    for (int k = 0; k < 3; ++k) put(float(s.p0(k, i)));
    const Eigen::Vector3d n = s.Normal(i);
    for (int k = 0; k < 3; ++k) put(float(n[k]));
    for (int k = 0; k < 3; ++k) *w++ = char(s.colour(k, i));
    put(float(s.radius[i]));
    for (int k = 0; k < 3; ++k) put(float(s.r0_mrp(k, i)));
  }
  WriteFileAtomic(path, out);
}

SurfelSet ReadSurfelsPly(const fs::path& path) {
  const std::string file = path.string();
  const std::string data = ReadFile(path);
  const size_t end = data.find("end_header\n");
  if (data.compare(0, 4, "ply\n") != 0 || end == std::string::npos || end > (1 << 20))
    throw InputError(file, "header", "expected a PLY file (\"ply\" ... \"end_header\")");
  std::istringstream header(data.substr(0, end));
  std::string line;
  std::getline(header, line);
  int64_t count = -1;
  bool in_vertex = false, seen_format = false;
  size_t record = 0;
  std::map<std::string, std::pair<size_t, std::string>> props;  // name -> (offset, type)
  int lineno = 1;
  while (std::getline(header, line)) {
    ++lineno;
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      std::string fmt_name, version;
      ls >> fmt_name >> version;
      if (fmt_name != "binary_little_endian" || version != "1.0")
        throw InputError(file, "format", "expected binary_little_endian 1.0", lineno);
      seen_format = true;
    } else if (word == "element") {
      std::string name;
      int64_t n = -1;
      ls >> name >> n;
      if (count >= 0 && in_vertex)
        throw InputError(file, "element", "expected the vertex element last", lineno);
      if (name != "vertex")
        throw InputError(file, "element", "expected only a vertex element", lineno);
      if (!ls || n < 0) throw InputError(file, "element vertex", "expected a count", lineno);
      count = n;
      in_vertex = true;
    } else if (word == "property") {
      std::string type, name;
      ls >> type;
      if (type == "list") throw InputError(file, "property", "expected no list properties", lineno);
      ls >> name;
      const int size = TypeSize(type);
      if (!in_vertex || size == 0 || name.empty())
        throw InputError(file, "property", "expected a scalar vertex property", lineno);
      if (!props.emplace(name, std::make_pair(record, type)).second)
        throw InputError(file, "property " + name, "expected each property once", lineno);
      record += size;
    } else if (word != "comment" && word != "obj_info" && !word.empty()) {
      throw InputError(file, "header", fmt::format("unexpected \"{}\"", word), lineno);
    }
  }
  if (!seen_format || count < 0) throw InputError(file, "header", "expected format and vertex");
  for (const Property& p : kProperties) {
    auto it = props.find(p.name);
    if (it == props.end())
      throw InputError(file, std::string("property ") + p.name, "expected this property");
    if (it->second.second != p.type &&
        !(std::string(p.type) == "float" && it->second.second == "float32"))
      throw InputError(file, std::string("property ") + p.name,
                       fmt::format("expected type {}", p.type));
  }
  const size_t body = end + std::strlen("end_header\n");
  const size_t available = data.size() - body;
  if (record == 0 || uint64_t(count) > available / record || available != record * size_t(count))
    throw InputError(file, "element vertex",
                     fmt::format("expected {} records of {} bytes after the header, found {} bytes",
                                 count, record, available));
  SurfelSet s;
  s.Resize(count);
  auto offset = [&](const char* name) { return props.at(name).first; };
  const size_t ox = offset("x"), oy = offset("y"), oz = offset("z"), ored = offset("red"),
               ogreen = offset("green"), oblue = offset("blue"), orad = offset("radius"),
               om[3] = {offset("mrp_x"), offset("mrp_y"), offset("mrp_z")};
  const char* base = data.data() + body;
  auto getf = [](const char* p) {
    float f;
    std::memcpy(&f, p, 4);
    return double(f);
  };
  for (int64_t i = 0; i < count; ++i) {
    const char* r = base + size_t(i) * record;
    s.p0.col(i) = Eigen::Vector3d(getf(r + ox), getf(r + oy), getf(r + oz));
    s.colour.col(i) << uint8_t(r[ored]), uint8_t(r[ogreen]), uint8_t(r[oblue]);
    s.radius[i] = getf(r + orad);
    for (int k = 0; k < 3; ++k) s.r0_mrp(k, i) = getf(r + om[k]);
  }
  if (const std::string problem = s.Check(); !problem.empty())
    throw InputError(file, "vertex", "expected valid surfels: " + problem);
  return s;
}

}  // namespace srf
