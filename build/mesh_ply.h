#pragma once
// The hull's surface on disk (hull/hull.ply): binary little-endian PLY 1.0 with a `vertex`
// element of float x y z nx ny nz and a `face` element of `list uchar int vertex_indices`
// (triangles), which MeshLab and CloudCompare open. A header line `comment cell_size <metres>`
// carries the hull's finest cell (the surfels' default spacing). The reader (its header through
// core/ply.h) accepts exactly that layout, checks the element counts against the file size
// before allocating, and every index against the vertex count.

#include "build/hull.h"
#include "core/fs.h"

namespace srf::build {

void WriteMeshPly(const fs::path& path, const TriangleMeshF& mesh);
// InputError naming the file and the problem for anything else.
TriangleMeshF ReadMeshPly(const fs::path& path);

}  // namespace srf::build
