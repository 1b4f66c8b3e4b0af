#pragma once
// The surfels' file (hull/surfels.ply): binary little-endian PLY 1.0, one `vertex` element with the
// float properties x y z nx ny nz (so MeshLab and CloudCompare show a point cloud with normals),
// uchar red green blue, then the project's own float properties radius mrp_x mrp_y mrp_z. The
// normal is redundant with the MRPs (their third column) and is what other programs read. The
// header is read by core/ply.h.

#include "core/fs.h"
#include "core/surfels.h"

namespace srf {

// Writes the PLY atomically. Throws InputError when Check() fails (nothing is written).
void WriteSurfelsPly(const fs::path& path, const SurfelSet& surfels);
// Reads a PLY written by WriteSurfelsPly (any property order; extra properties skipped).
// InputError naming the file and the problem for a malformed, truncated or hostile file: the
// vertex count is checked against the file size before anything is allocated.
SurfelSet ReadSurfelsPly(const fs::path& path);

}  // namespace srf
