#include "build/mesh_ply.h"

#include <cstdlib>
#include <cstring>

#include <fmt/format.h>

#include "core/error.h"
#include "core/ply.h"

namespace srf::build {
namespace {

constexpr char kVertexProps[] =
    "property float x\nproperty float y\nproperty float z\n"
    "property float nx\nproperty float ny\nproperty float nz\n";
constexpr char kFaceProps[] = "property list uchar int vertex_indices\n";

// The hull's layout: vertex (float x y z nx ny nz), then face (list uchar int vertex_indices).
bool IsHullLayout(const PlyHeader& h) {
  if (h.elements.size() != 2 || h.elements[0].name != "vertex" || h.elements[1].name != "face")
    return false;
  const std::vector<PlyProperty>& v = h.elements[0].properties;
  const char* names[] = {"x", "y", "z", "nx", "ny", "nz"};
  if (v.size() != 6) return false;
  for (int i = 0; i < 6; ++i)
    if (v[i].name != names[i] || v[i].is_list || v[i].type != PlyType::kFloat32) return false;
  const std::vector<PlyProperty>& f = h.elements[1].properties;
  return f.size() == 1 && f[0].name == "vertex_indices" && f[0].is_list &&
         f[0].count_type == PlyType::kUint8 && f[0].type == PlyType::kInt32;
}

}  // namespace

void WriteMeshPly(const fs::path& path, const TriangleMeshF& mesh) {
  std::string out = fmt::format(
      "ply\nformat binary_little_endian 1.0\ncomment srfkit visual hull\ncomment cell_size "
      "{:.17g}\n"
      "element vertex {}\n{}element face {}\n{}end_header\n",
      mesh.cell_size, mesh.NumVertices(), kVertexProps, mesh.NumFaces(), kFaceProps);
  const size_t header = out.size();
  out.resize(header + size_t(mesh.NumVertices()) * 24 + size_t(mesh.NumFaces()) * 13);
  char* p = out.data() + header;
  for (int64_t v = 0; v < mesh.NumVertices(); ++v) {
    std::memcpy(p, &mesh.xyz[3 * v], 12);
    std::memcpy(p + 12, &mesh.normal[3 * v], 12);
    p += 24;
  }
  for (int64_t f = 0; f < mesh.NumFaces(); ++f) {
    *p = 3;
    std::memcpy(p + 1, &mesh.faces[3 * f], 12);
    p += 13;
  }
  WriteFileAtomic(path, out);
}

TriangleMeshF ReadMeshPly(const fs::path& path) {
  const std::string file = path.string();
  const std::string data = ReadFile(path);
  const PlyHeader header = ParsePlyHeader(data, file);
  if (header.format != PlyFormat::kBinaryLittleEndian)
    throw InputError(file, "format", "binary_little_endian 1.0", header.format_line);
  double cell_size = 0;
  for (const std::string& c : header.comments)
    if (c.rfind("cell_size ", 0) == 0) {
      cell_size = std::atof(c.c_str() + 10);
      if (!(cell_size >= 0 && cell_size < 1e3))
        throw InputError(file, "cell_size", "a non-negative size in metres");
    }
  if (!IsHullLayout(header))
    throw InputError(file, "header",
                     "element vertex (float x y z nx ny nz) and element face (list uchar int)");
  // The header's check keeps both counts within the file; here they must fill it exactly.
  const uint64_t nv = header.elements[0].count, nf = header.elements[1].count;
  const uint64_t body = data.size() - header.body;
  if (nv * 24 + nf * 13 != body)
    throw InputError(file, "element counts",
                     fmt::format("{} vertices and {} faces in {} bytes of data", nv, nf, body));
  TriangleMeshF mesh;
  mesh.cell_size = cell_size;
  mesh.xyz.resize(size_t(nv) * 3);
  mesh.normal.resize(size_t(nv) * 3);
  mesh.faces.resize(size_t(nf) * 3);
  const char* p = data.data() + header.body;
  for (uint64_t v = 0; v < nv; ++v, p += 24) {
    std::memcpy(&mesh.xyz[3 * v], p, 12);
    std::memcpy(&mesh.normal[3 * v], p + 12, 12);
  }
  for (uint64_t f = 0; f < nf; ++f, p += 13) {
    if (uint8_t(*p) != 3) throw InputError(file, fmt::format("face {}", f), "a triangle");
    std::memcpy(&mesh.faces[3 * f], p + 1, 12);
    for (int a = 0; a < 3; ++a)
      if (mesh.faces[3 * f + a] < 0 || uint64_t(mesh.faces[3 * f + a]) >= nv)
        throw InputError(file, fmt::format("face {}", f),
                         fmt::format("vertex indices below {}", nv));
  }
  return mesh;
}

}  // namespace srf::build
