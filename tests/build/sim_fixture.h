#pragma once
// Cut-down simulated rigs for the build stage's tests: sim-small with fewer steps, arm positions
// and pixels (the focal length scaled with the image), and a scene file for a lone sphere.

#include <string>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <opencv2/core/mat.hpp>

#include "core/fs.h"
#include "core/rig.h"
#include "sim/sim_world.h"
#include "sim/truth_scan.h"

namespace srf::build::testing {

// The sphere of the accuracy tests: centre (0, 0, 0.1) m, radius 0.05 m, off the table.
inline const Eigen::Vector3d kSphereCentre(0, 0, 0.1);
inline constexpr double kSphereRadius = 0.05;

inline fs::path WriteSphereScene(const fs::path& dir) {
  fs::create_directories(dir);
  fs::path path = dir / "sphere.yaml";
  WriteFileAtomic(
      path, fmt::format(R"(scene:
  name: sphere
  backdrop_radiance: 0.01
  backlight_radiance: 2.0
  lamp_intensity: 4.0
parts:
  - name: ball
    pose: {{translation_m: [{}, {}, {}]}}
    shapes: [{{type: sphere, radius_m: {}}}]
    material:
      diffuse: [0.6, 0.5, 0.4]
      specular: {{model: blinn_phong, ks: 0.2, exponent: 40}}
)",
                        kSphereCentre.x(), kSphereCentre.y(), kSphereCentre.z(), kSphereRadius));
  return path;
}

// sim-small with `steps` table steps, `positions` arm positions and side x side images.
inline std::string SmallRigYaml(int steps, int positions, int side, const std::string& scene) {
  YAML::Node root = YAML::LoadFile(SRF_SOURCE_DIR "/configs/rigs/sim-small.yaml");
  root["turntable"]["steps"] = steps;
  root["lamp_arm"]["positions"] = positions;
  for (YAML::Node cam : root["cameras"]) {
    cam["width"] = side;
    cam["height"] = side;
    const double f = 800.0 * side / 256;
    cam["intrinsics"]["fx"] = f;
    cam["intrinsics"]["fy"] = f;
    cam["intrinsics"]["cx"] = (side - 1) / 2.0;
    cam["intrinsics"]["cy"] = (side - 1) / 2.0;
  }
  root["sim"]["scene"] = scene;
  return YAML::Dump(root);
}

// The object's true mask of view (camera, step): pixels with alpha >= 0.5.
inline cv::Mat TrueMask(sim::SimWorld& world, int camera, int step) {
  const auto geo = world.View(camera, world.true_rig().turntable.AngleDeg(step));
  cv::Mat mask(geo->height, geo->width, CV_8UC1);
  for (int y = 0; y < geo->height; ++y)
    for (int x = 0; x < geo->width; ++x)
      mask.at<uint8_t>(y, x) = geo->alpha[size_t(y) * geo->width + x] >= 0.5f ? 255 : 0;
  return mask;
}

}  // namespace srf::build::testing
