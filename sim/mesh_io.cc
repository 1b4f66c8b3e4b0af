#include "sim/mesh_io.h"

#include <algorithm>
#include <bit>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>

#include <fmt/format.h>

#include "core/error.h"

namespace srf::sim {
namespace {

constexpr size_t kMaxFileBytes = size_t(2) << 30;
constexpr size_t kMaxPolygon = 4096;

// Whitespace-separated tokens of a text file, with '#' comments and line numbers.
class Tokens {
 public:
  Tokens(std::string_view text, std::string file) : s_(text), file_(std::move(file)) {}

  // The next token, or empty at the end. Stops at a newline when `in_line` is set.
  std::string_view Next(bool in_line = false) {
    while (pos_ < s_.size()) {
      const char c = s_[pos_];
      if (c == '#') {
        while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
      } else if (c == '\n') {
        if (in_line) return {};
        ++line_;
        ++pos_;
      } else if (c == ' ' || c == '\t' || c == '\r' || c == '\f' || c == '\v') {
        ++pos_;
      } else {
        break;
      }
    }
    const size_t b = pos_;
    while (pos_ < s_.size() && !std::isspace(static_cast<unsigned char>(s_[pos_])) &&
           s_[pos_] != '#')
      ++pos_;
    return s_.substr(b, pos_ - b);
  }
  // Skips to just after the next newline.
  void NextLine() {
    while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
    if (pos_ < s_.size()) {
      ++pos_;
      ++line_;
    }
  }
  bool AtEnd() const { return pos_ >= s_.size(); }
  size_t Remaining() const { return s_.size() - pos_; }
  int line() const { return line_; }

  InputError Fail(const std::string& what) const { return InputError(file_, "", what, line_); }

  double Number(const char* what) {
    const std::string_view t = Next();
    if (t.empty()) throw Fail(fmt::format("file ends where {} was expected", what));
    return ParseNumber(t, what);
  }
  double ParseNumber(std::string_view t, const char* what) const {
    double v = 0;
    const char* b = t.data();
    if (!t.empty() && t[0] == '+') ++b;
    const auto [end, ec] = std::from_chars(b, t.data() + t.size(), v);
    if (ec != std::errc() || end != t.data() + t.size() || !std::isfinite(v))
      throw Fail(fmt::format("{}: expected a finite number, got \"{}\"", what, Shown(t)));
    return v;
  }
  int64_t Integer(const char* what) {
    const std::string_view t = Next();
    if (t.empty()) throw Fail(fmt::format("file ends where {} was expected", what));
    return ParseInteger(t, what);
  }
  int64_t ParseInteger(std::string_view t, const char* what) const {
    int64_t v = 0;
    const char* b = t.data();
    if (!t.empty() && t[0] == '+') ++b;
    const auto [end, ec] = std::from_chars(b, t.data() + t.size(), v);
    if (ec != std::errc() || end != t.data() + t.size())
      throw Fail(fmt::format("{}: expected an integer, got \"{}\"", what, Shown(t)));
    return v;
  }
  static std::string Shown(std::string_view t) {
    return std::string(t.substr(0, 40)) + (t.size() > 40 ? "..." : "");
  }

 private:
  std::string_view s_;
  std::string file_;
  size_t pos_ = 0;
  int line_ = 1;
};

// A count read from a file: positive where required, within the global limit, and small enough
// that `min_bytes` per element still fit in what is left of the file.
size_t CheckedCount(int64_t n, size_t min_bytes, size_t remaining, const char* what,
                    const std::function<InputError(const std::string&)>& fail) {
  if (n < 0) throw fail(fmt::format("{} count {} is negative", what, n));
  if (size_t(n) > kMaxMeshElements)
    throw fail(fmt::format("{} count {} is above the limit of {}", what, n, kMaxMeshElements));
  if (size_t(n) * min_bytes > remaining)
    throw fail(fmt::format("{} count {} does not fit in the {} bytes left in the file", what, n,
                           remaining));
  return size_t(n);
}

void AddPolygon(const std::vector<int64_t>& poly, size_t num_vertices, TriangleMesh* mesh,
                const std::function<InputError(const std::string&)>& fail) {
  if (poly.size() < 3)
    throw fail(fmt::format("a face has {} vertices, at least 3 are needed", poly.size()));
  for (int64_t i : poly)
    if (i < 0 || size_t(i) >= num_vertices)
      throw fail(
          fmt::format("face vertex index {} is outside 0..{}", i, int64_t(num_vertices) - 1));
  for (size_t k = 1; k + 1 < poly.size(); ++k) {
    if (mesh->NumTriangles() >= kMaxMeshElements)
      throw fail(fmt::format("more than {} triangles", kMaxMeshElements));
    mesh->indices.insert(mesh->indices.end(),
                         {uint32_t(poly[0]), uint32_t(poly[k]), uint32_t(poly[k + 1])});
  }
}

void CheckNonEmpty(const TriangleMesh& m, const std::string& file) {
  if (m.NumTriangles() == 0) throw InputError(file, "", "the mesh has no faces");
}

// Binary PLY reading with bounds checks.
struct BinaryCursor {
  const unsigned char* p;
  const unsigned char* end;
  bool big_endian;
  std::string file;

  template <typename T>
  T Read() {
    if (size_t(end - p) < sizeof(T))
      throw InputError(file, "", "binary data ends early (truncated file)");
    unsigned char b[sizeof(T)];
    std::memcpy(b, p, sizeof(T));
    p += sizeof(T);
    if (big_endian != (std::endian::native == std::endian::big)) std::reverse(b, b + sizeof(T));
    T v;
    std::memcpy(&v, b, sizeof(T));
    return v;
  }
};

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

bool PlyTypeOf(std::string_view name, PlyType* t) {
  static const std::pair<const char*, PlyType> kNames[] = {
      {"char", PlyType::kI8},    {"int8", PlyType::kI8},     {"uchar", PlyType::kU8},
      {"uint8", PlyType::kU8},   {"short", PlyType::kI16},   {"int16", PlyType::kI16},
      {"ushort", PlyType::kU16}, {"uint16", PlyType::kU16},  {"int", PlyType::kI32},
      {"int32", PlyType::kI32},  {"uint", PlyType::kU32},    {"uint32", PlyType::kU32},
      {"float", PlyType::kF32},  {"float32", PlyType::kF32}, {"double", PlyType::kF64},
      {"float64", PlyType::kF64}};
  for (const auto& [n, v] : kNames)
    if (name == n) {
      *t = v;
      return true;
    }
  return false;
}

size_t PlySize(PlyType t) {
  switch (t) {
    case PlyType::kI8:
    case PlyType::kU8:
      return 1;
    case PlyType::kI16:
    case PlyType::kU16:
      return 2;
    case PlyType::kF64:
      return 8;
    default:
      return 4;
  }
}

double ReadBinary(BinaryCursor& c, PlyType t) {
  switch (t) {
    case PlyType::kI8:
      return c.Read<int8_t>();
    case PlyType::kU8:
      return c.Read<uint8_t>();
    case PlyType::kI16:
      return c.Read<int16_t>();
    case PlyType::kU16:
      return c.Read<uint16_t>();
    case PlyType::kI32:
      return c.Read<int32_t>();
    case PlyType::kU32:
      return c.Read<uint32_t>();
    case PlyType::kF32:
      return c.Read<float>();
    case PlyType::kF64:
      return c.Read<double>();
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  bool is_list = false;
  PlyType count_type = PlyType::kU8;
  PlyType type = PlyType::kF32;
};

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> props;
};

}  // namespace

TriangleMesh ParseOff(std::string_view text, const std::string& file) {
  Tokens tk(text, file);
  auto fail = [&](const std::string& w) { return tk.Fail(w); };
  const std::string_view magic = tk.Next();
  if (magic != "OFF") throw tk.Fail("expected the OFF header (\"OFF\")");
  const size_t nv = CheckedCount(tk.Integer("the vertex count"), 6, tk.Remaining(), "vertex", fail);
  const size_t nf = CheckedCount(tk.Integer("the face count"), 8, tk.Remaining(), "face", fail);
  tk.Integer("the edge count");
  TriangleMesh mesh;
  mesh.positions.reserve(nv * 3);
  for (size_t i = 0; i < nv; ++i) {
    for (int k = 0; k < 3; ++k) mesh.positions.push_back(float(tk.Number("a vertex coordinate")));
    // Optional per-vertex extras (colour) would follow on the same line: skip them.
    while (!tk.Next(true).empty()) {
    }
  }
  std::vector<int64_t> poly;
  for (size_t f = 0; f < nf; ++f) {
    const int64_t n = tk.Integer("a face's vertex count");
    if (n < 3 || size_t(n) > kMaxPolygon)
      throw tk.Fail(fmt::format("face {} has {} vertices; expected 3..{}", f, n, kMaxPolygon));
    poly.clear();
    for (int64_t k = 0; k < n; ++k) poly.push_back(tk.Integer("a face vertex index"));
    AddPolygon(poly, nv, &mesh, fail);
    while (!tk.Next(true).empty()) {
    }
  }
  CheckNonEmpty(mesh, file);
  return mesh;
}

// Above the 150-line limit of .clang-tidy, one of four functions whose split into named steps
// is not done yet.
// NOLINTNEXTLINE(readability-function-size)
TriangleMesh ParsePly(std::string_view data, const std::string& file) {
  auto fail = [&](const std::string& w) { return InputError(file, "", w); };
  const size_t header_end = data.find("end_header");
  if (data.substr(0, 3) != "ply" || header_end == std::string_view::npos)
    throw fail("not a PLY file (expected \"ply\" ... \"end_header\")");
  size_t body = data.find('\n', header_end);
  if (body == std::string_view::npos) throw fail("the file ends right after end_header");
  ++body;
  Tokens header(data.substr(0, header_end), file);
  header.NextLine();
  std::string format;
  std::vector<PlyElement> elements;
  while (!header.AtEnd()) {
    const std::string_view key = header.Next(true);
    if (key.empty() || key == "comment" || key == "obj_info") {
      header.NextLine();
      continue;
    }
    if (key == "format") {
      format = std::string(header.Next(true));
      if (header.Next(true) != "1.0") throw header.Fail("only PLY format version 1.0 is known");
    } else if (key == "element") {
      PlyElement e;
      e.name = std::string(header.Next(true));
      const int64_t n = header.ParseInteger(header.Next(true), "element count");
      if (n < 0 || size_t(n) > kMaxMeshElements)
        throw header.Fail(
            fmt::format("element {} count {} is outside 0..{}", e.name, n, kMaxMeshElements));
      e.count = size_t(n);
      elements.push_back(std::move(e));
    } else if (key == "property") {
      if (elements.empty()) throw header.Fail("a property before any element");
      PlyProperty p;
      std::string_view t = header.Next(true);
      if (t == "list") {
        p.is_list = true;
        if (!PlyTypeOf(header.Next(true), &p.count_type) || !PlyTypeOf(header.Next(true), &p.type))
          throw header.Fail("unknown type in a list property");
        if (p.count_type == PlyType::kF32 || p.count_type == PlyType::kF64)
          throw header.Fail("a list count must have an integer type");
      } else if (!PlyTypeOf(t, &p.type)) {
        throw header.Fail(fmt::format("unknown property type \"{}\"", Tokens::Shown(t)));
      }
      p.name = std::string(header.Next(true));
      elements.back().props.push_back(std::move(p));
    } else {
      throw header.Fail(fmt::format("unknown header line \"{}\"", Tokens::Shown(key)));
    }
    header.NextLine();
  }
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian")
    throw fail("format must be ascii, binary_little_endian or binary_big_endian");

  const PlyElement* vertex_el = nullptr;
  const PlyElement* face_el = nullptr;
  int ix = -1, iy = -1, iz = -1, iface = -1;
  for (const auto& e : elements) {
    if (e.name == "vertex") {
      vertex_el = &e;
      for (size_t i = 0; i < e.props.size(); ++i) {
        if (e.props[i].is_list) continue;
        if (e.props[i].name == "x") ix = int(i);
        if (e.props[i].name == "y") iy = int(i);
        if (e.props[i].name == "z") iz = int(i);
      }
    } else if (e.name == "face") {
      face_el = &e;
      for (size_t i = 0; i < e.props.size(); ++i)
        if (e.props[i].is_list &&
            (e.props[i].name == "vertex_indices" || e.props[i].name == "vertex_index"))
          iface = int(i);
    }
  }
  if (!vertex_el || ix < 0 || iy < 0 || iz < 0)
    throw fail("needs a vertex element with x, y and z properties");
  if (!face_el || iface < 0) throw fail("needs a face element with a vertex_indices list");

  const size_t remaining = data.size() - body;
  // Every element takes at least one byte per property (binary) or two characters (ASCII).
  for (const auto& e : elements)
    CheckedCount(int64_t(e.count), std::max<size_t>(1, e.props.size()), remaining, e.name.c_str(),
                 fail);

  TriangleMesh mesh;
  const size_t nv = vertex_el->count;
  mesh.positions.resize(nv * 3);
  std::vector<int64_t> poly;
  std::vector<double> values;
  if (format == "ascii") {
    Tokens tk(data.substr(body), file);
    for (const auto& e : elements) {
      for (size_t i = 0; i < e.count; ++i) {
        for (size_t k = 0; k < e.props.size(); ++k) {
          const PlyProperty& p = e.props[k];
          if (!p.is_list) {
            const double v = tk.Number("a property value");
            if (&e == vertex_el) {
              if (int(k) == ix) mesh.positions[3 * i] = float(v);
              if (int(k) == iy) mesh.positions[3 * i + 1] = float(v);
              if (int(k) == iz) mesh.positions[3 * i + 2] = float(v);
            }
            continue;
          }
          const int64_t n = tk.Integer("a list count");
          if (n < 0 || size_t(n) > kMaxPolygon)
            throw tk.Fail(fmt::format("list of {} items; expected 0..{}", n, kMaxPolygon));
          poly.clear();
          for (int64_t j = 0; j < n; ++j) poly.push_back(tk.Integer("a list item"));
          if (&e == face_el && int(k) == iface) AddPolygon(poly, nv, &mesh, fail);
        }
      }
    }
  } else {
    BinaryCursor c{reinterpret_cast<const unsigned char*>(data.data()) + body,
                   reinterpret_cast<const unsigned char*>(data.data()) + data.size(),
                   format == "binary_big_endian", file};
    for (const auto& e : elements) {
      for (size_t i = 0; i < e.count; ++i) {
        for (size_t k = 0; k < e.props.size(); ++k) {
          const PlyProperty& p = e.props[k];
          if (!p.is_list) {
            const double v = ReadBinary(c, p.type);
            if (&e == vertex_el) {
              if (!std::isfinite(v)) throw fail(fmt::format("vertex {} is not finite", i));
              if (int(k) == ix) mesh.positions[3 * i] = float(v);
              if (int(k) == iy) mesh.positions[3 * i + 1] = float(v);
              if (int(k) == iz) mesh.positions[3 * i + 2] = float(v);
            }
            continue;
          }
          const double n = ReadBinary(c, p.count_type);
          if (n < 0 || n > double(kMaxPolygon))
            throw fail(
                fmt::format("{} {}: list of {} items; expected 0..{}", e.name, i, n, kMaxPolygon));
          if (size_t(c.end - c.p) < size_t(n) * PlySize(p.type))
            throw fail("binary data ends early (truncated file)");
          poly.clear();
          for (int64_t j = 0; j < int64_t(n); ++j) {
            const double v = ReadBinary(c, p.type);
            if (!(v >= -1e18 && v <= 1e18)) throw fail("a list item is not an index");
            poly.push_back(int64_t(v));
          }
          if (&e == face_el && int(k) == iface) AddPolygon(poly, nv, &mesh, fail);
        }
      }
    }
  }
  for (float v : mesh.positions)
    if (!std::isfinite(v)) throw fail("a vertex coordinate is not finite (or beyond float range)");
  CheckNonEmpty(mesh, file);
  return mesh;
}

TriangleMesh ParseObj(std::string_view text, const std::string& file) {
  Tokens tk(text, file);
  auto fail = [&](const std::string& w) { return tk.Fail(w); };
  TriangleMesh mesh;
  std::vector<int64_t> poly;
  while (!tk.AtEnd()) {
    const std::string_view key = tk.Next(true);
    if (key == "v") {
      if (mesh.NumVertices() >= kMaxMeshElements)
        throw tk.Fail(fmt::format("more than {} vertices", kMaxMeshElements));
      for (int k = 0; k < 3; ++k)
        mesh.positions.push_back(float(tk.ParseNumber(tk.Next(true), "a vertex coordinate")));
      if (!std::isfinite(mesh.positions.back()))
        throw tk.Fail("a vertex coordinate is beyond float range");
    } else if (key == "f") {
      poly.clear();
      for (std::string_view t = tk.Next(true); !t.empty(); t = tk.Next(true)) {
        // v, v/vt, v//vn or v/vt/vn: the vertex is the first field.
        const std::string_view v = t.substr(0, t.find('/'));
        int64_t i = tk.ParseInteger(v, "a face vertex index");
        if (i == 0) throw tk.Fail("OBJ face indices start at 1 (got 0)");
        // Negative indices count back from the last vertex read so far.
        i = i > 0 ? i - 1 : int64_t(mesh.NumVertices()) + i;
        if (i < 0 || size_t(i) >= mesh.NumVertices())
          throw tk.Fail(fmt::format("face vertex {} refers to a vertex not defined before it",
                                    Tokens::Shown(t)));
        poly.push_back(i);
        if (poly.size() > kMaxPolygon) throw tk.Fail("a face has too many vertices");
      }
      AddPolygon(poly, mesh.NumVertices(), &mesh, fail);
    }
    // Everything else (vt, vn, o, g, s, usemtl, mtllib, l, p) carries nothing the tracer needs.
    tk.NextLine();
  }
  CheckNonEmpty(mesh, file);
  return mesh;
}

TriangleMesh LoadMesh(const fs::path& path) {
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(file, "", "cannot open the mesh file (does it exist?)");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0 || size_t(size) > kMaxFileBytes)
    throw InputError(file, "", "the mesh file is larger than 2 GiB");
  in.seekg(0);
  std::string data(size_t(size), '\0');
  if (!in.read(data.data(), size)) throw InputError(file, "", "cannot read the mesh file");
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  if (ext == ".off") return ParseOff(data, file);
  if (ext == ".ply") return ParsePly(data, file);
  if (ext == ".obj") return ParseObj(data, file);
  throw InputError(file, "", "unknown mesh format (expected .off, .ply or .obj)");
}

}  // namespace srf::sim
