#include "sim/scene.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "core/error.h"
#include "core/yaml_map.h"

namespace srf::sim {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// A colour: one number (grey) or [r, g, b].
Eigen::Vector3f GetColor(YamlMap& m, const std::string& key, const Eigen::Vector3f& fallback) {
  if (!m.Has(key)) {
    m.Raw(key);
    return fallback;
  }
  const YAML::Node n = m.Raw(key);
  if (n.IsScalar()) {
    const double v = ConvertScalar<double>(n, m.file(), m.KeyPath(key), Check::kNonNegative);
    return Eigen::Vector3f::Constant(float(v));
  }
  const std::vector<double> v = m.GetVector(key, 3);
  for (double c : v)
    if (c < 0) throw m.ErrorAt(key, "expected non-negative colour values");
  return Eigen::Vector3d(v[0], v[1], v[2]).cast<float>();
}

// rotation_deg: [x, y, z], rotations about the fixed x, then y, then z axes: R = Rz Ry Rx.
Rigid3d ParsePose(YamlMap& parent, const std::string& key) {
  Rigid3d pose;
  auto m = parent.OptionalMap(key);
  if (!m) return pose;
  if (m->Has("translation_m")) {
    const auto t = m->GetVector("translation_m", 3);
    pose.translation = Eigen::Vector3d(t[0], t[1], t[2]);
  }
  if (m->Has("rotation_deg")) {
    const auto r = m->GetVector("rotation_deg", 3);
    pose.rotation = Eigen::AngleAxisd(r[2] * kDeg, Eigen::Vector3d::UnitZ()) *
                    Eigen::AngleAxisd(r[1] * kDeg, Eigen::Vector3d::UnitY()) *
                    Eigen::AngleAxisd(r[0] * kDeg, Eigen::Vector3d::UnitX());
  }
  m->Finish();
  return pose;
}

fs::path Resolve(const fs::path& p, const fs::path& base_dir) {
  return p.is_absolute() ? p : base_dir / p;
}

Texture ParseTexture(YamlMap& m, const std::string& key, const fs::path& base_dir) {
  Texture t;
  if (!m.Has(key)) {
    m.Raw(key);
    return t;
  }
  const YAML::Node n = m.Raw(key);
  if (!n.IsMap()) {
    t.a = GetColor(m, key, t.a);
    return t;
  }
  YamlMap d = m.Map(key);
  const std::string kind = d.Get<std::string>("texture", std::string("constant"));
  static const std::pair<const char*, TextureKind> kKinds[] = {{"constant", TextureKind::kConstant},
                                                               {"checker", TextureKind::kChecker},
                                                               {"stripes", TextureKind::kStripes},
                                                               {"wood", TextureKind::kWood},
                                                               {"image", TextureKind::kImage}};
  bool found = false;
  for (const auto& [name, k] : kKinds)
    if (kind == name) {
      t.kind = k;
      found = true;
    }
  if (!found)
    throw d.ErrorAt(
        "texture",
        fmt::format("expected constant, checker, stripes, wood or image, got \"{}\"", kind));
  t.a = GetColor(d, "a", t.a);
  t.b = GetColor(d, "b", t.b);
  t.scale_m = d.Get<double>("scale_m", t.scale_m, Check::kPositive);
  const std::string mapping = d.Get<std::string>("mapping", std::string("cylindrical"));
  if (mapping == "planar")
    t.mapping = TextureMapping::kPlanar;
  else if (mapping == "cylindrical")
    t.mapping = TextureMapping::kCylindrical;
  else if (mapping == "spherical")
    t.mapping = TextureMapping::kSpherical;
  else
    throw d.ErrorAt("mapping", "expected planar, cylindrical or spherical");
  if (t.kind == TextureKind::kImage) {
    const fs::path f = Resolve(d.Get<std::string>("file"), base_dir);
    try {
      t.image = LoadTextureImage(f.string(), d.KeyPath("file"));
    } catch (const InputError& e) {
      throw d.ErrorAt("file", e.what());
    }
  } else if (d.Has("file")) {
    throw d.ErrorAt("file", "only an image texture has a file");
  }
  d.Finish();
  return t;
}

Material ParseMaterial(YamlMap& m, const std::string& default_name, const fs::path& base_dir) {
  Material mat;
  mat.name = m.Get<std::string>("name", default_name);
  if (auto d = m.OptionalMap("dielectric")) {
    for (const char* other : {"diffuse", "specular", "transmission"})
      if (m.Has(other))
        throw m.ErrorAt(other, "a dielectric has no diffuse, specular or transmission term");
    mat.ior = d->Get<double>("ior", Check::kPositive);
    mat.absorption_per_m = GetColor(*d, "absorption_per_m", Eigen::Vector3f::Zero());
    d->Finish();
    if (const std::string err = mat.Check(); !err.empty()) throw m.ErrorAt("dielectric", err);
    return mat;
  }
  mat.diffuse = ParseTexture(m, "diffuse", base_dir);
  mat.transmission = GetColor(m, "transmission", Eigen::Vector3f::Zero());
  if (auto s = m.OptionalMap("specular")) {
    const std::string model = s->Get<std::string>("model");
    if (model == "blinn_phong") {
      mat.lobe = LobeModel::kBlinnPhong;
      mat.exponent = s->Get<double>("exponent", mat.exponent, Check::kPositive);
    } else if (model == "ward") {
      mat.lobe = LobeModel::kWard;
      mat.alpha_x = s->Get<double>("alpha_x", mat.alpha_x, Check::kPositive);
      mat.alpha_y = s->Get<double>("alpha_y", mat.alpha_x, Check::kPositive);
      if (s->Has("tangent")) {
        const YAML::Node tn = s->Raw("tangent");
        if (tn.IsScalar()) {
          if (tn.Scalar() != "circumferential")
            throw s->ErrorAt("tangent", "expected circumferential or an axis [x, y, z]");
          mat.tangent_kind = TangentKind::kCircumferential;
        } else {
          const auto a = s->GetVector("tangent", 3);
          mat.tangent_axis = Eigen::Vector3d(a[0], a[1], a[2]);
          if (mat.tangent_axis.norm() < 1e-9)
            throw s->ErrorAt("tangent", "expected a non-zero axis");
          mat.tangent_axis.normalize();
        }
      }
    } else {
      throw s->ErrorAt("model", fmt::format("expected blinn_phong or ward, got \"{}\"", model));
    }
    mat.ks = GetColor(*s, "ks", Eigen::Vector3f::Constant(0.1f));
    s->Finish();
    if (const std::string err = mat.Check(); !err.empty()) throw m.ErrorAt("specular", err);
  }
  if (const std::string err = mat.Check(); !err.empty()) throw m.ErrorAt("diffuse", err);
  return mat;
}

// Applies up-axis change and fit_height_m to a mesh's vertices.
void FitMesh(TriangleMesh* mesh, bool y_up, double fit_height, double scale) {
  float* p = mesh->positions.data();
  const size_t n = mesh->NumVertices();
  if (y_up)  // (x, y, z) -> (x, -z, y): +90 degrees about x takes y to z.
    for (size_t i = 0; i < n; ++i) {
      const float y = p[3 * i + 1], z = p[3 * i + 2];
      p[3 * i + 1] = -z;
      p[3 * i + 2] = y;
    }
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::max());
  Eigen::Vector3d hi = -lo;
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], double(p[3 * i + k]));
      hi[k] = std::max(hi[k], double(p[3 * i + k]));
    }
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  if (fit_height > 0) {
    if (hi.z() - lo.z() <= 0) throw RuntimeError("mesh is flat in z: cannot fit its height");
    scale = fit_height / (hi.z() - lo.z());
    offset = -Eigen::Vector3d(0.5 * (lo.x() + hi.x()), 0.5 * (lo.y() + hi.y()), lo.z());
  }
  for (size_t i = 0; i < n; ++i)
    for (int k = 0; k < 3; ++k) p[3 * i + k] = float((p[3 * i + k] + offset[k]) * scale);
}

Shape ParseShape(YamlMap& s, const fs::path& base_dir) {
  Shape shape;
  const std::string type = s.Get<std::string>("type");
  if (type == "sphere") {
    shape.kind = ShapeKind::kSphere;
    shape.size.setConstant(s.Get<double>("radius_m", Check::kPositive));
  } else if (type == "ellipsoid") {
    shape.kind = ShapeKind::kEllipsoid;
    const auto r = s.GetVector("radii_m", 3);
    shape.size = Eigen::Vector3d(r[0], r[1], r[2]);
    if (shape.size.minCoeff() <= 0) throw s.ErrorAt("radii_m", "expected positive radii");
  } else if (type == "cylinder") {
    shape.kind = ShapeKind::kCylinder;
    const double r = s.Get<double>("radius_m", Check::kPositive);
    shape.size = Eigen::Vector3d(r, r, 0.5 * s.Get<double>("height_m", Check::kPositive));
  } else if (type == "box") {
    shape.kind = ShapeKind::kBox;
    const auto e = s.GetVector("size_m", 3);
    shape.size = 0.5 * Eigen::Vector3d(e[0], e[1], e[2]);
    if (shape.size.minCoeff() <= 0) throw s.ErrorAt("size_m", "expected positive sizes");
  } else if (type == "cup") {
    shape.kind = ShapeKind::kCup;
    const double r = s.Get<double>("radius_m", Check::kPositive);
    const double inner = s.Get<double>("inner_radius_m", Check::kPositive);
    const double h = s.Get<double>("height_m", Check::kPositive);
    shape.floor_m = s.Get<double>("floor_m", Check::kPositive);
    if (inner >= r) throw s.ErrorAt("inner_radius_m", "expected less than radius_m");
    if (shape.floor_m >= h) throw s.ErrorAt("floor_m", "expected less than height_m");
    shape.size = Eigen::Vector3d(r, inner, 0.5 * h);
  } else if (type == "torus") {
    shape.kind = ShapeKind::kTorus;
    const double big = s.Get<double>("major_radius_m", Check::kPositive);
    const double small = s.Get<double>("minor_radius_m", Check::kPositive);
    if (small >= big) throw s.ErrorAt("minor_radius_m", "expected less than major_radius_m");
    shape.size = Eigen::Vector3d(big, small, 0);
  } else if (type == "mesh") {
    shape.kind = ShapeKind::kMesh;
    const fs::path f = Resolve(s.Get<std::string>("file"), base_dir);
    const std::string up = s.Get<std::string>("up_axis", std::string("z"));
    if (up != "z" && up != "y") throw s.ErrorAt("up_axis", "expected y or z");
    const double fit = s.Get<double>("fit_height_m", 0.0, Check::kNonNegative);
    const double scale = s.Get<double>("scale", 1.0, Check::kPositive);
    auto mesh = std::make_shared<TriangleMesh>();
    try {
      *mesh = LoadMesh(f);
    } catch (const InputError& e) {
      throw s.ErrorAt("file", e.what());
    }
    FitMesh(mesh.get(), up == "y", fit, scale);
    shape.mesh = std::move(mesh);
  } else {
    throw s.ErrorAt(
        "type",
        fmt::format("expected sphere, ellipsoid, cylinder, cup, box, torus or mesh, got \"{}\"",
                    type));
  }
  shape.part_from_shape = ParsePose(s, "pose");
  s.Finish();
  return shape;
}

}  // namespace

int Scene::FindPart(const std::string& n) const {
  for (size_t i = 0; i < parts.size(); ++i)
    if (parts[i].name == n) return int(i);
  return -1;
}

Scene ParseScene(const YAML::Node& root, const std::string& file, const fs::path& base_dir) {
  YamlMap top(root, file);
  Scene scene;
  scene.source = file;
  {
    YamlMap s = top.Map("scene");
    scene.name = s.Get<std::string>("name");
    scene.backdrop_radiance = GetColor(s, "backdrop_radiance", scene.backdrop_radiance);
    scene.backlight_radiance = GetColor(s, "backlight_radiance", scene.backlight_radiance);
    scene.lamp_intensity = GetColor(s, "lamp_intensity", scene.lamp_intensity);
    scene.backlight_distance_m =
        s.Get<double>("backlight_distance_m", scene.backlight_distance_m, Check::kPositive);
    s.Finish();
  }
  for (YamlMap& p : top.MapList("parts")) {
    Part part;
    part.name = p.Get<std::string>("name");
    if (scene.FindPart(part.name) >= 0)
      throw p.ErrorAt("name", fmt::format("duplicate part name \"{}\"", part.name));
    part.acq_from_part = ParsePose(p, "pose");
    for (YamlMap& s : p.MapList("shapes")) part.shapes.push_back(ParseShape(s, base_dir));
    if (part.shapes.empty()) throw p.ErrorAt("shapes", "expected at least one shape");
    YamlMap m = p.Map("material");
    scene.materials.push_back(ParseMaterial(m, part.name, base_dir));
    m.Finish();
    part.material = int(scene.materials.size()) - 1;
    p.Finish();
    scene.parts.push_back(std::move(part));
  }
  if (scene.parts.empty()) throw top.ErrorAt("parts", "expected at least one part");
  top.Finish();
  return scene;
}

Scene LoadScene(const fs::path& path) {
  return ParseScene(YamlMap::LoadFile(path.string()), path.string(), path.parent_path());
}

fs::path ResolveScenePath(const std::string& name, const fs::path& rig_file) {
  const fs::path rig_dir = rig_file.parent_path();
  fs::path p(name);
  if (p.has_extension()) {
    if (p.is_absolute()) return p;
    if (fs::exists(rig_dir / p)) return rig_dir / p;
    return p;
  }
  for (const fs::path& c : {rig_dir / ".." / "scenes" / (name + ".yaml"),
                            fs::path(SRF_CONFIG_DIR) / "scenes" / (name + ".yaml")})
    if (fs::exists(c)) return c;
  throw InputError(rig_file.string(), "sim.scene",
                   fmt::format("no scene \"{}\" (looked for {}.yaml in ../scenes beside the rig "
                               "and in {}/scenes)",
                               name, name, SRF_CONFIG_DIR));
}

}  // namespace srf::sim
