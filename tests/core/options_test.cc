#include "core/options.h"

#include <gtest/gtest.h>

namespace srf {
namespace {

struct DemoOptions {
  int depth = 8;
  double pca_error = 0.01;
  bool keep_raw = false;
  std::string method = "rig";
  template <typename V>
  void Visit(V&& v) {
    v("depth", depth, "octree depth");
    v("pca_error", pca_error, "relative error target");
    v("keep_raw", keep_raw, "keep raw brackets");
    v("method", method, "rig or colmap");
  }
  std::string Check() const {
    if (depth < 1 || depth > 12) return "depth: expected 1..12";
    if (method != "rig" && method != "colmap") return "method: expected rig or colmap";
    return {};
  }
};

TEST(Options, FromYamlAndUnknownKeyRejected) {
  DemoOptions o;
  OptionsFromYaml(YAML::Load("depth: 9\nkeep_raw: true"), "c.yaml", "build", &o);
  EXPECT_EQ(o.depth, 9);
  EXPECT_TRUE(o.keep_raw);
  EXPECT_DOUBLE_EQ(o.pca_error, 0.01);
  try {
    OptionsFromYaml(YAML::Load("depht: 9"), "c.yaml", "build", &o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("build.depht"), std::string::npos) << e.what();
  }
  EXPECT_THROW(OptionsFromYaml(YAML::Load("depth: deep"), "c.yaml", "", &o), InputError);
}

TEST(Options, FlagsOverrideConfigAndUnknownFlagsFail) {
  DemoOptions o;
  CLI::App app;
  OptionFlags flags;
  AddOptionFlags(&app, o, &flags);
  const char* argv[] = {"srf", "--pca-error", "0.05", "--method", "colmap"};
  app.parse(5, const_cast<char**>(argv));
  OptionsFromYaml(YAML::Load("pca_error: 0.2\ndepth: 10"), "c.yaml", "", &o);
  ApplyOptionFlags(flags, &o);
  EXPECT_DOUBLE_EQ(o.pca_error, 0.05);
  EXPECT_EQ(o.depth, 10);
  EXPECT_EQ(o.method, "colmap");

  CLI::App app2;
  OptionFlags f2;
  AddOptionFlags(&app2, DemoOptions{}, &f2);
  const char* bad[] = {"srf", "--pca-eror", "0.05"};
  EXPECT_THROW(app2.parse(3, const_cast<char**>(bad)), CLI::ParseError);

  CLI::App app3;
  OptionFlags f3;
  AddOptionFlags(&app3, DemoOptions{}, &f3);
  const char* badval[] = {"srf", "--depth", "x"};
  app3.parse(3, const_cast<char**>(badval));
  DemoOptions o3;
  EXPECT_THROW(ApplyOptionFlags(f3, &o3), InputError);
}

TEST(Options, CheckAndEffectiveOptions) {
  DemoOptions o;
  o.depth = 20;
  EXPECT_THROW(CheckOptions(o), InputError);
  o.depth = 5;
  CheckOptions(o);
  const auto j = OptionsToJson(o);
  EXPECT_EQ(j["depth"], 5);
  EXPECT_EQ(j["method"], "rig");
  DemoOptions back;
  OptionsFromYaml(YAML::Load(OptionsToYaml(o)), "eff.yaml", "", &back);
  EXPECT_EQ(back.depth, 5);
  EXPECT_DOUBLE_EQ(back.pca_error, o.pca_error);
}

enum class Shape { kSphere, kBox };
inline constexpr EnumName<Shape> kShapeNames[] = {{Shape::kSphere, "sphere", "round"},
                                                  {Shape::kBox, "box"}};
constexpr std::span<const EnumName<Shape>> NamesOf(Shape) { return kShapeNames; }

struct ShapeOptions {
  Shape shape = Shape::kSphere;
  template <typename V>
  void Visit(V&& v) {
    v("shape", shape, "the solid");
  }
  std::string Check() const { return {}; }
};

// An enum field is read, written and listed by the names of its table, and a name not in it is
// an error that names the key and every name.
TEST(Options, EnumFieldsByName) {
  EXPECT_STREQ(NameOf(Shape::kBox), "box");
  EXPECT_EQ(NameList<Shape>(), "sphere or box");
  EXPECT_EQ(NameHelp<Shape>(), "sphere (round) or box");
  ShapeOptions o;
  OptionsFromYaml(YAML::Load("shape: box"), "c.yaml", "sim", &o);
  EXPECT_EQ(o.shape, Shape::kBox);
  EXPECT_EQ(OptionsToJson(o)["shape"], "box");
  ShapeOptions back;
  OptionsFromYaml(YAML::Load(OptionsToYaml(o)), "eff.yaml", "", &back);
  EXPECT_EQ(back.shape, Shape::kBox);
  try {
    OptionsFromYaml(YAML::Load("shape: cone"), "c.yaml", "sim", &o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("sim.shape: expected sphere or box, got \"cone\""),
              std::string::npos)
        << e.what();
  }

  CLI::App app;
  OptionFlags flags;
  AddOptionFlags(&app, ShapeOptions{}, &flags);
  EXPECT_NE(app.help().find("the solid: sphere (round) or box (default: sphere)"),
            std::string::npos)
      << app.help();
  const char* argv[] = {"srf", "--shape", "cone"};
  app.parse(3, const_cast<char**>(argv));
  try {
    ApplyOptionFlags(flags, &o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("shape: expected sphere or box"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace srf
