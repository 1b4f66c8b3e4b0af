#include "scan/surfels_ply.h"

#include <cstring>
#include <map>

#include <fmt/format.h>

#include "core/error.h"
#include "core/ply.h"

namespace srf {

namespace {

// Our properties, in the order the writer puts them.
struct Property {
  const char* name;
  PlyType type;
};
constexpr Property kProperties[] = {
    {"x", PlyType::kFloat32},      {"y", PlyType::kFloat32},     {"z", PlyType::kFloat32},
    {"nx", PlyType::kFloat32},     {"ny", PlyType::kFloat32},    {"nz", PlyType::kFloat32},
    {"red", PlyType::kUint8},      {"green", PlyType::kUint8},   {"blue", PlyType::kUint8},
    {"radius", PlyType::kFloat32}, {"mrp_x", PlyType::kFloat32}, {"mrp_y", PlyType::kFloat32},
    {"mrp_z", PlyType::kFloat32}};

}  // namespace

void WriteSurfelsPly(const fs::path& path, const SurfelSet& s) {
  if (const std::string problem = s.Check(); !problem.empty())
    throw InputError(path.string(), "surfels", "expected valid surfels: " + problem);
  std::string out = fmt::format(
      "ply\nformat binary_little_endian 1.0\ncomment srfkit surfels (docs/FORMATS.md)\n"
      "element vertex {}\n",
      s.size());
  for (const Property& p : kProperties)
    out += fmt::format("property {} {}\n", PlyTypeName(p.type), p.name);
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
  const PlyHeader header = ParsePlyHeader(data, file);
  if (header.format != PlyFormat::kBinaryLittleEndian)
    throw InputError(file, "format", "expected binary_little_endian 1.0", header.format_line);
  if (header.elements.empty()) throw InputError(file, "header", "expected format and vertex");
  for (const PlyElement& e : header.elements)
    if (e.name != "vertex" || &e != &header.elements[0])
      throw InputError(file, "element", "expected only a vertex element", e.line);
  const PlyElement& vertex = header.elements[0];
  const auto count = int64_t(vertex.count);
  size_t record = 0;
  std::map<std::string, std::pair<size_t, PlyType>> props;  // name -> (offset, type)
  for (const PlyProperty& p : vertex.properties) {
    if (p.is_list) throw InputError(file, "property", "expected no list properties", p.line);
    props.emplace(p.name, std::make_pair(record, p.type));
    record += PlyTypeSize(p.type);
  }
  for (const Property& p : kProperties) {
    auto it = props.find(p.name);
    if (it == props.end())
      throw InputError(file, std::string("property ") + p.name, "expected this property");
    if (it->second.second != p.type)
      throw InputError(file, std::string("property ") + p.name,
                       fmt::format("expected type {}", PlyTypeName(p.type)));
  }
  // The header's check keeps count * record within the file; here it must be the whole body.
  const size_t available = data.size() - header.body;
  if (available != record * size_t(count))
    throw InputError(file, "element vertex",
                     fmt::format("expected {} records of {} bytes after the header, found {} bytes",
                                 count, record, available));
  SurfelSet s;
  s.Resize(count);
  auto offset = [&](const char* name) { return props.at(name).first; };
  const size_t ox = offset("x"), oy = offset("y"), oz = offset("z"), ored = offset("red"),
               ogreen = offset("green"), oblue = offset("blue"), orad = offset("radius"),
               om[3] = {offset("mrp_x"), offset("mrp_y"), offset("mrp_z")};
  const char* base = data.data() + header.body;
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
