#include "pipeline/truth.h"

#include <vector>

#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "scan/layout.h"
#include "scan/surfels_ply.h"

namespace srf::pipeline {

sim::HullTruthComparison CompareScanHull(const fs::path& scan, sim::SimWorld& world,
                                         const CalibratedRig& rig, const Rigid3d& est_from_true,
                                         int stride) {
  std::vector<cv::Mat> masks;
  masks.reserve(size_t(rig.NumViews()));
  for (int v = 0; v < rig.NumViews(); ++v) {
    const fs::path p = scan / layout::Mask(rig.cameras[rig.CameraOfView(v)].id, rig.StepOfView(v));
    cv::Mat m = cv::imread(p.string(), cv::IMREAD_GRAYSCALE);
    if (m.empty()) throw InputError(p.string(), "", "a silhouette PNG (run `srf build`)");
    masks.push_back(m);
  }
  return sim::CompareHullWithTruth(world, rig, masks, ReadSurfelsPly(scan / layout::kSurfels),
                                   est_from_true, stride);
}

}  // namespace srf::pipeline
