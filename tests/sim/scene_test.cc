#include "sim/scene.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "core/yaml_map.h"

namespace srf::sim {
namespace {

std::string ErrorOf(const std::string& yaml) {
  try {
    ParseScene(YamlMap::LoadString(yaml, "s.yaml"), "s.yaml", ".");
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Scene, LoadsTheDoll) {
  const Scene s = LoadScene(fs::path(SRF_SOURCE_DIR) / "configs/scenes/doll.yaml");
  EXPECT_EQ(s.name, "doll");
  for (const char* p :
       {"base", "skirt", "body", "ribbon", "head", "braid", "arm_left", "arm_right"})
    EXPECT_GE(s.FindPart(p), 0) << p;
  EXPECT_EQ(s.materials.size(), s.parts.size());
  const Material& base = s.materials[s.parts[s.FindPart("base")].material];
  EXPECT_EQ(base.diffuse.kind, TextureKind::kWood);
  EXPECT_EQ(base.lobe, LobeModel::kBlinnPhong);
  const Material& braid = s.materials[s.parts[s.FindPart("braid")].material];
  EXPECT_EQ(braid.lobe, LobeModel::kWard);
  EXPECT_NE(braid.alpha_x, braid.alpha_y);
  EXPECT_EQ(s.parts[s.FindPart("arm_left")].shapes.size(), 2u);  // a union
}

TEST(Scene, LoadsTheBunnyFromTheInstalledPackage) {
  if (!fs::exists("/usr/share/doc/opencv-doc/examples/viz/data/bunny.ply"))
    GTEST_SKIP() << "opencv-doc is not installed (scripts/install-deps)";
  const Scene s = LoadScene(fs::path(SRF_SOURCE_DIR) / "configs/scenes/bunny.yaml");
  const Shape& m = s.parts[s.FindPart("bunny")].shapes[0];
  ASSERT_TRUE(m.mesh);
  // fit_height_m: 0.18 stands the bunny on z = 0 with that height.
  float lo = 1e9f, hi = -1e9f;
  for (size_t i = 0; i < m.mesh->NumVertices(); ++i) {
    lo = std::min(lo, m.mesh->positions[3 * i + 2]);
    hi = std::max(hi, m.mesh->positions[3 * i + 2]);
  }
  EXPECT_NEAR(lo, 0.f, 1e-6f);
  EXPECT_NEAR(hi, 0.18f, 1e-5f);
}

TEST(Scene, ErrorsNameTheKeyAndLine) {
  const std::string head = "scene: {name: t}\nparts:\n  - name: a\n";
  EXPECT_NE(
      ErrorOf(head + "    shapes: [{type: sphere, radius_m: 1, radius_mm: 1}]\n    material: {}\n")
          .find("s.yaml:4: parts[0].shapes[0].radius_mm: unknown key"),
      std::string::npos)
      << ErrorOf(head +
                 "    shapes: [{type: sphere, radius_m: 1, radius_mm: 1}]\n    material: {}\n");
  EXPECT_NE(ErrorOf(head + "    shapes: [{type: cone, radius_m: 1}]\n    material: {}\n")
                .find("parts[0].shapes[0].type: expected sphere"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "    shapes: [{type: sphere, radius_m: -1}]\n    material: {}\n")
                .find("radius_m: expected a positive number"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head +
                    "    shapes: [{type: sphere, radius_m: 1}]\n    material:\n      diffuse: 0.9\n"
                    "      specular: {model: ward, ks: 0.3}\n")
                .find("not energy conserving"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "    shapes: [{type: mesh, file: /nonexistent.off}]\n    material: {}\n")
                .find("parts[0].shapes[0].file"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "    shapes: [{type: sphere, radius_m: 1}]\n    material: {}\n"
                           "  - name: a\n    shapes: [{type: sphere, radius_m: 1}]\n"
                           "    material: {}\n")
                .find("duplicate part name"),
            std::string::npos);
  EXPECT_NE(ErrorOf("scene: {name: t}\nparts: []\n").find("at least one part"), std::string::npos);
}

TEST(Scene, GlassTranslucencyAndCupsAreCheckedByName) {
  const std::string head = "scene: {name: t}\nparts:\n  - name: a\n";
  const std::string ball = "    shapes: [{type: sphere, radius_m: 1}]\n";
  auto error_of = [&](const std::string& part) { return ErrorOf(head + part); };
  EXPECT_NE(error_of(ball + "    material: {dielectric: {ior: 1.5}, diffuse: 0.5}\n")
                .find("parts[0].material.diffuse: a dielectric has no diffuse"),
            std::string::npos);
  EXPECT_NE(
      error_of(ball + "    material: {dielectric: {ior: 0.5}}\n").find("ior must be in [1, 4]"),
      std::string::npos);
  EXPECT_NE(error_of(ball + "    material: {dielectric: {ior: 1.5, absorption_per_m: -1}}\n")
                .find("parts[0].material.dielectric.absorption_per_m: expected a non-negative"),
            std::string::npos);
  EXPECT_NE(error_of(ball + "    material: {diffuse: 0.6, transmission: 0.5}\n")
                .find("transmission 0.500 > 1"),
            std::string::npos);
  EXPECT_NE(
      error_of("    shapes: [{type: cup, radius_m: 0.04, inner_radius_m: 0.05, height_m: 0.1, "
               "floor_m: 0.01}]\n    material: {}\n")
          .find("parts[0].shapes[0].inner_radius_m: expected less than radius_m"),
      std::string::npos);
  EXPECT_NE(
      error_of("    shapes: [{type: cup, radius_m: 0.04, inner_radius_m: 0.03, height_m: 0.1, "
               "floor_m: 0.2}]\n    material: {}\n")
          .find("floor_m: expected less than height_m"),
      std::string::npos);
  const Scene ok = ParseScene(YamlMap::LoadString(head + ball +
                                                      "    material: {dielectric: {ior: 1.33, "
                                                      "absorption_per_m: [1, 2, 3]}}\n",
                                                  "s.yaml"),
                              "s.yaml", ".");
  EXPECT_TRUE(ok.materials[0].dielectric());
  EXPECT_DOUBLE_EQ(ok.materials[0].ior, 1.33);
  EXPECT_EQ(ok.materials[0].absorption_per_m, Eigen::Vector3f(1, 2, 3));
}

TEST(Scene, ResolvesBareNamesAndPaths) {
  const fs::path rig = fs::path(SRF_SOURCE_DIR) / "configs/rigs/sim-small.yaml";
  EXPECT_TRUE(fs::exists(ResolveScenePath("doll", rig)));
  EXPECT_TRUE(fs::exists(ResolveScenePath("doll", "/tmp/elsewhere/rig.yaml")));
  EXPECT_THROW(ResolveScenePath("no-such-scene", rig), InputError);
}

}  // namespace
}  // namespace srf::sim
