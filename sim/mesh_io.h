#pragma once
// Triangle meshes for the simulated scenes: OFF, PLY (ASCII and binary, either byte order; the
// header read by core/ply.h) and OBJ. Files come from outside, so every reader checks every count
// against the bytes that are left before allocating, every index against the vertex count, and
// every number for being finite; a truncated, malformed or hostile file is an InputError naming the
// file and, for text formats, the line. Polygons are split into triangle fans.

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "core/fs.h"

namespace srf::sim {

// Arrays of attributes in Embree's layouts: positions as x, y, z floats per vertex, indices as
// three vertex numbers per triangle.
struct TriangleMesh {
  std::vector<float> positions;
  std::vector<uint32_t> indices;
  size_t NumVertices() const { return positions.size() / 3; }
  size_t NumTriangles() const { return indices.size() / 3; }
};

// Largest mesh accepted: 2^26 vertices or triangles, files up to 2 GiB.
inline constexpr size_t kMaxMeshElements = size_t(1) << 26;

// Reads by extension (.off, .ply, .obj, any case).
TriangleMesh LoadMesh(const fs::path& path);
// `file` names the data in errors.
TriangleMesh ParseOff(std::string_view text, const std::string& file);
TriangleMesh ParsePly(std::string_view data, const std::string& file);
TriangleMesh ParseObj(std::string_view text, const std::string& file);

}  // namespace srf::sim
