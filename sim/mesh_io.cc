#include "sim/mesh_io.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <functional>
#include <limits>

#include <fmt/format.h>

#include "core/error.h"
#include "core/file_extension.h"
#include "core/ply.h"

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

TriangleMesh ParsePly(std::string_view data, const std::string& file) {
  auto fail = [&](const std::string& w) { return InputError(file, "", w); };
  const PlyHeader header = ParsePlyHeader(data, file);
  for (const PlyElement& e : header.elements)
    if (e.count > kMaxMeshElements)
      throw InputError(
          file, "",
          fmt::format("element {} count {} is outside 0..{}", e.name, e.count, kMaxMeshElements),
          e.line);

  const PlyElement* vertex_el = nullptr;
  const PlyElement* face_el = nullptr;
  int ix = -1, iy = -1, iz = -1, iface = -1;
  for (const auto& e : header.elements) {
    if (e.name == "vertex") {
      vertex_el = &e;
      for (size_t i = 0; i < e.properties.size(); ++i) {
        if (e.properties[i].is_list) continue;
        if (e.properties[i].name == "x") ix = int(i);
        if (e.properties[i].name == "y") iy = int(i);
        if (e.properties[i].name == "z") iz = int(i);
      }
    } else if (e.name == "face") {
      face_el = &e;
      for (size_t i = 0; i < e.properties.size(); ++i)
        if (e.properties[i].is_list &&
            (e.properties[i].name == "vertex_indices" || e.properties[i].name == "vertex_index"))
          iface = int(i);
    }
  }
  if (!vertex_el || ix < 0 || iy < 0 || iz < 0)
    throw fail("needs a vertex element with x, y and z properties");
  if (!face_el || iface < 0) throw fail("needs a face element with a vertex_indices list");

  TriangleMesh mesh;
  const size_t nv = vertex_el->count;
  mesh.positions.resize(nv * 3);
  std::vector<int64_t> poly;
  if (header.format == PlyFormat::kAscii) {
    Tokens tk(data.substr(header.body), file);
    for (const auto& e : header.elements) {
      for (size_t i = 0; i < e.count; ++i) {
        for (size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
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
    PlyBinaryReader c(data, header, file);
    for (const auto& e : header.elements) {
      for (size_t i = 0; i < e.count; ++i) {
        for (size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (!p.is_list) {
            const double v = c.Read(p.type, e.name);
            if (&e == vertex_el) {
              if (!std::isfinite(v)) throw fail(fmt::format("vertex {} is not finite", i));
              if (int(k) == ix) mesh.positions[3 * i] = float(v);
              if (int(k) == iy) mesh.positions[3 * i + 1] = float(v);
              if (int(k) == iz) mesh.positions[3 * i + 2] = float(v);
            }
            continue;
          }
          const double n = c.Read(p.count_type, e.name);
          if (n < 0 || n > double(kMaxPolygon))
            throw fail(
                fmt::format("{} {}: list of {} items; expected 0..{}", e.name, i, n, kMaxPolygon));
          if (c.Remaining() < size_t(n) * PlyTypeSize(p.type))
            throw fail("binary data ends early (truncated file)");
          poly.clear();
          for (int64_t j = 0; j < int64_t(n); ++j) {
            const double v = c.Read(p.type, e.name);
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
  const std::string ext = LowerExtension(path);
  if (ext == ".off") return ParseOff(data, file);
  if (ext == ".ply") return ParsePly(data, file);
  if (ext == ".obj") return ParseObj(data, file);
  throw InputError(file, "", "unknown mesh format (expected .off, .ply or .obj)");
}

}  // namespace srf::sim
