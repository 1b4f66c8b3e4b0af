#pragma once
// A std::vector<Eigen::Vector3d> as a nanoflann dataset (the adaptor interface nanoflann's
// KDTreeSingleIndexAdaptor calls), for the k-d trees of the renderer's view blending and the
// simulator's truth comparison. The vector must outlive the tree. Needs no nanoflann header:
// nanoflann stays a private dependency of the libraries that build trees.

#include <cstddef>
#include <vector>

#include <Eigen/Core>

namespace srf {

struct PointCloud3d {
  const std::vector<Eigen::Vector3d>* points;
  size_t kdtree_get_point_count() const { return points->size(); }
  double kdtree_get_pt(size_t i, size_t d) const { return (*points)[i][int(d)]; }
  // No precomputed bounding box: nanoflann computes it.
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

}  // namespace srf
