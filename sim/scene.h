#pragma once
// A simulated object on the turntable: parts, each one or more shapes (their
// union) with one material, placed in the acq frame (origin on the table axis at the table top,
// z up, metres). Scenes are YAML files in configs/scenes/; the schema is
// here and in configs/scenes/doll.yaml, which uses nearly every key.
//
//   scene: {name: doll, backdrop_radiance: [..], backlight_radiance: [..], lamp_intensity: [..],
//           backlight_distance_m: 0.3}
//   parts:
//     - name: head
//       pose: {translation_m: [0, 0, 0.2], rotation_deg: [0, 0, 0]}   # acq_from_part
//       shapes: [{type: sphere, radius_m: 0.025}]
//       material: {diffuse: [0.8, 0.6, 0.5], specular: {model: blinn_phong, ks: 0.1, exponent: 40}}
//     - name: glass                    # configs/scenes/mug.yaml
//       material: {dielectric: {ior: 1.5, absorption_per_m: [2, 1, 0.5]}}
//     - name: leaf                     # configs/scenes/leaf.yaml
//       material: {diffuse: [0.1, 0.2, 0.05], transmission: [0.2, 0.45, 0.1]}
//
// Shape types: sphere (radius_m), ellipsoid (radii_m), cylinder (radius_m, height_m, centred on
// its origin along z, capped), cup (radius_m, inner_radius_m, height_m, floor_m: a cylinder
// hollowed from the top down to floor_m above its bottom, centred like the cylinder), box (size_m),
// torus (major_radius_m, minor_radius_m, around z), mesh (file; optional fit_height_m to scale it
// and stand it on z = 0 centred on the axis, up_axis: y for y-up files). Each shape may have its
// own pose inside the part.

#include <memory>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>
#include <Eigen/Core>

#include "core/fs.h"
#include "core/geometry.h"
#include "sim/material.h"
#include "sim/mesh_io.h"

namespace srf::sim {

enum class ShapeKind { kSphere, kEllipsoid, kCylinder, kCup, kBox, kTorus, kMesh };

struct Shape {
  ShapeKind kind = ShapeKind::kSphere;
  Rigid3d part_from_shape;
  // sphere/ellipsoid: semi-axes; cylinder: (r, r, half height); box: half extents;
  // torus: (major R, minor r, unused); cup: (outer radius, inner radius, half height).
  Eigen::Vector3d size = Eigen::Vector3d::Ones();
  double floor_m = 0;                        // cup: thickness of its floor
  std::shared_ptr<const TriangleMesh> mesh;  // kMesh, vertices in the shape's frame
};

struct Part {
  std::string name;
  Rigid3d acq_from_part;
  std::vector<Shape> shapes;
  int material = 0;  // index into Scene::materials
};

struct Scene {
  std::string name;
  fs::path source;
  std::vector<Part> parts;
  std::vector<Material> materials;  // one per part, in part order
  // Radiance of the backdrop seen around the object, lamps on or off (known, so the silhouette
  // stage can separate it), and of the backlit plate when the backlight is on.
  Eigen::Vector3f backdrop_radiance{0.01f, 0.01f, 0.01f};
  Eigen::Vector3f backlight_radiance{2.0f, 2.0f, 2.0f};
  // How far beyond the table axis the backlit plate stands, along each camera's optical axis
  // (what chains through glass see of it: sim/tracer.h, BacklightPlate).
  double backlight_distance_m = 0.3;
  // Radiant intensity of every lamp (W/sr per channel): irradiance I cos(theta) / d^2.
  Eigen::Vector3f lamp_intensity{4.0f, 4.0f, 4.0f};

  int FindPart(const std::string& name) const;  // -1 when absent
};

// Loads and checks a scene file; throws InputError naming the file, key and line.
Scene LoadScene(const fs::path& path);
// `file` names the YAML in errors; relative mesh and texture paths resolve against `base_dir`.
Scene ParseScene(const YAML::Node& root, const std::string& file, const fs::path& base_dir);

// A scene named by a rig's `sim.scene`: a path to a .yaml file (relative to the rig file's
// folder, then the working folder), or a bare name looked up as <name>.yaml in ../scenes next to
// the rig file and in the source tree's configs/scenes.
fs::path ResolveScenePath(const std::string& name_or_path, const fs::path& rig_file);

}  // namespace srf::sim
