#include "build/mesh_ply.h"

#include <cstring>
#include <sstream>

#include <fmt/format.h>

#include "core/error.h"

namespace srf::build {
namespace {

constexpr char kVertexProps[] =
    "property float x\nproperty float y\nproperty float z\n"
    "property float nx\nproperty float ny\nproperty float nz\n";
constexpr char kFaceProps[] = "property list uchar int vertex_indices\n";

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
  const size_t end = data.find("end_header\n");
  if (data.rfind("ply\n", 0) != 0 || end == std::string::npos || end > 4096)
    throw InputError(file, "header", "a PLY header ending in end_header");
  const std::string header = data.substr(0, end);
  std::istringstream in(header);
  std::string line, expected_vertex = kVertexProps, vertex_props, face_props;
  int64_t nv = -1, nf = -1;
  double cell_size = 0;
  int section = 0;
  while (std::getline(in, line)) {
    if (line.rfind("element vertex ", 0) == 0) {
      nv = std::atoll(line.c_str() + 15), section = 1;
    } else if (line.rfind("element face ", 0) == 0) {
      nf = std::atoll(line.c_str() + 13), section = 2;
    } else if (line.rfind("property ", 0) == 0) {
      (section == 1 ? vertex_props : face_props) += line + "\n";
    } else if (line.rfind("comment cell_size ", 0) == 0) {
      cell_size = std::atof(line.c_str() + 18);
      if (!(cell_size >= 0 && cell_size < 1e3))
        throw InputError(file, "cell_size", "a non-negative size in metres");
    } else if (line.rfind("format ", 0) == 0 && line != "format binary_little_endian 1.0") {
      throw InputError(file, "format", "binary_little_endian 1.0");
    }
  }
  if (nv < 0 || nf < 0 || vertex_props != kVertexProps || face_props != kFaceProps)
    throw InputError(file, "header",
                     "element vertex (float x y z nx ny nz) and element face (list uchar int)");
  const uint64_t body = data.size() - (end + 11);
  if (uint64_t(nv) > body / 24 || uint64_t(nf) > body / 13 ||
      uint64_t(nv) * 24 + uint64_t(nf) * 13 != body)
    throw InputError(file, "element counts",
                     fmt::format("{} vertices and {} faces in {} bytes of data", nv, nf, body));
  TriangleMeshF mesh;
  mesh.cell_size = cell_size;
  mesh.xyz.resize(size_t(nv) * 3);
  mesh.normal.resize(size_t(nv) * 3);
  mesh.faces.resize(size_t(nf) * 3);
  const char* p = data.data() + end + 11;
  for (int64_t v = 0; v < nv; ++v, p += 24) {
    std::memcpy(&mesh.xyz[3 * v], p, 12);
    std::memcpy(&mesh.normal[3 * v], p + 12, 12);
  }
  for (int64_t f = 0; f < nf; ++f, p += 13) {
    if (uint8_t(*p) != 3) throw InputError(file, fmt::format("face {}", f), "a triangle");
    std::memcpy(&mesh.faces[3 * f], p + 1, 12);
    for (int a = 0; a < 3; ++a)
      if (mesh.faces[3 * f + a] < 0 || mesh.faces[3 * f + a] >= nv)
        throw InputError(file, fmt::format("face {}", f),
                         fmt::format("vertex indices below {}", nv));
  }
  return mesh;
}

}  // namespace srf::build
