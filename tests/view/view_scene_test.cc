// srf view's frame source on the real renderer (view/view_scene.h), on a tiny simulated scan
// (tests/render/sim_scan_fixture.h): the initial state's frame is `srf render --frame`'s still
// byte for byte, a saved key renders the same frame again, the warp amounts act, drafts are
// small JPEGs; and the hostile-input checks with the renderer behind the server.

#include <unistd.h>

#include <cmath>
#include <random>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "render/render_job.h"
#include "tests/render/sim_scan_fixture.h"
#include "tests/view/hostile.h"
#include "view/server.h"
#include "view/view_scene.h"

namespace srf::view {
namespace {

class ViewSceneTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / fmt::format("srf_view_scene_{}", ::getpid()));
    fs::remove_all(*dir_);
    const std::string yaml = render::testing::TinyRigYaml(48, 3, 4, 2, 2);
    auto world = sim::SimWorld::FromRig(ParseRig(YAML::Load(yaml), "tiny.yaml"));
    render::testing::SimScanOptions so;
    so.spacing_m = 0.005;
    render::testing::WriteSimScan(*world, yaml, *dir_ / "scan", so);
    WriteFileAtomic(*dir_ / "anim.yaml",
                    "fps: 6\nframes: 7\ncamera: {view: 3, width: 40, height: 32}\n"
                    "lights:\n  - {type: point, position_m: [1, 0.5, 1], color: [1, 0.5, 0.2]}\n"
                    "warps:\n  - type: twist\n    keys:\n"
                    "      - {time_s: 0, angle_deg_per_m: 0}\n"
                    "      - {time_s: 1, angle_deg_per_m: 250}\n");
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path Scan() { return *dir_ / "scan"; }
  static std::string Anim() { return (*dir_ / "anim.yaml").string(); }

  // `srf render SCAN --anim A --frame T --out DIR`'s still.png.
  static std::string RenderStill(const std::string& anim, double t, const std::string& name) {
    render::RenderJob job;
    job.scan = Scan();
    job.animation = anim;
    job.out_dir = *dir_ / name;
    job.still_time_s = t;
    job.quiet = true;
    render::RunRenderJob(job, {});
    return ReadFile(job.out_dir / "still.png");
  }

  static cv::Mat Decode(const std::string& bytes) {
    return cv::imdecode(cv::Mat(1, int(bytes.size()), CV_8U, const_cast<char*>(bytes.data())),
                        cv::IMREAD_COLOR);
  }

  static fs::path* dir_;
};
fs::path* ViewSceneTest::dir_ = nullptr;

TEST_F(ViewSceneTest, TheFirstFrameIsSrfRendersStillByteForByte) {
  ViewScene scene(Scan(), Anim());
  const EncodedFrame f = scene.Render(scene.initial_state(), Quality::kFull);
  EXPECT_EQ(f.format, "png");
  EXPECT_EQ(f.width, 40);
  EXPECT_EQ(f.height, 32);
  EXPECT_GT(f.visible_surfels, 0);
  EXPECT_EQ(f.bytes, RenderStill(Anim(), 0, "still0"));
  // At another time too: the twist at 0.5 s.
  ViewState s = scene.initial_state();
  s.time_s = 0.5;
  EXPECT_EQ(scene.Render(s, Quality::kFull).bytes, RenderStill(Anim(), 0.5, "still05"));
  EXPECT_EQ(scene.Still(s, StillFormat::kPng), RenderStill(Anim(), 0.5, "still05"));
  const std::string exr = scene.Still(s, StillFormat::kExr);
  EXPECT_EQ(exr.substr(0, 4), std::string("\x76\x2f\x31\x01", 4)) << "an OpenEXR file";
}

TEST_F(ViewSceneTest, DraftsAreSmallJpegsOfTheFastPreset) {
  ViewScene scene(Scan(), Anim());
  ViewState s = scene.initial_state();
  s.width = 600;
  s.height = 300;
  const EncodedFrame f = scene.Render(s, Quality::kDraft);
  EXPECT_EQ(f.format, "jpeg");
  EXPECT_EQ(f.width, 256);
  EXPECT_EQ(f.height, 128);
  EXPECT_EQ(uint8_t(f.bytes[0]), 0xff);
  EXPECT_EQ(uint8_t(f.bytes[1]), 0xd8);
  EXPECT_EQ(scene.Options(s, Quality::kDraft).k_views, [] {
    render::RenderOptions o;
    render::RenderOptions::FromPreset(render::RenderPreset::kFast, &o);
    return o.k_views;
  }());
  const cv::Mat img = Decode(f.bytes);
  EXPECT_EQ(img.cols, 256);
  EXPECT_GT(cv::norm(img, cv::NORM_L1), 0) << "a black draft";
}

// A key saved at 0.5 s with the camera, lights, an environment and a warp amount set renders,
// through `srf render`, the frame the viewer showed.
TEST_F(ViewSceneTest, ASavedKeyRendersTheSameFrame) {
  ViewScene scene(Scan(), Anim());
  ViewState s = scene.initial_state();
  s.time_s = 0.5;
  s.camera = ViewCamera{{0.6, 0.5, 0.4}, {0, 0, 0.1}, {0, 0, 1}, 35};
  s.lights = std::vector<ViewLight>{{{0.8, -0.5, 0.9}, {0.2, 0.6, 1}, 1.5}};
  s.environment.name = "studio";
  s.environment.rotation_deg = 30;
  s.warp_amounts = {1.5};
  const std::string key = scene.Key(s);
  WriteFileAtomic(*dir_ / "key.yaml", key);
  const cv::Mat viewer = Decode(scene.Still(s, StillFormat::kPng));
  const cv::Mat rendered = Decode(RenderStill((*dir_ / "key.yaml").string(), 0, "key"));
  ASSERT_EQ(viewer.size(), rendered.size()) << key;
  cv::Mat diff;
  cv::absdiff(viewer, rendered, diff);
  double max_diff = 0;
  cv::minMaxLoc(diff.reshape(1), nullptr, &max_diff);
  EXPECT_LE(max_diff, 1) << "8-bit levels apart\n" << key;
  EXPECT_GT(cv::norm(viewer, cv::NORM_L1), 0);
}

TEST_F(ViewSceneTest, WarpAmountsAct) {
  ViewScene scene(Scan(), Anim());
  ViewState s = scene.initial_state();
  s.time_s = 1;
  const render::FrameSpec full = scene.Spec(s, 40, 32);
  s.warp_amounts = {0};
  const render::FrameSpec none = scene.Spec(s, 40, 32);
  const Eigen::Vector3d p(0.02, 0.01, 0.15);
  EXPECT_GT((full.warp.Evaluate(p) - p).norm(), 1e-3);
  EXPECT_LT((none.warp.Evaluate(p) - p).norm(), 1e-15);
  s.warp_amounts = {1};
  const std::string twisted = scene.Render(s, Quality::kFull).bytes;
  s.warp_amounts = {0};
  EXPECT_NE(scene.Render(s, Quality::kFull).bytes, twisted);
}

TEST_F(ViewSceneTest, TheSceneDocumentDescribesTheAnimation) {
  ViewScene scene(Scan(), Anim());
  const nlohmann::json j = nlohmann::json::parse(scene.SceneJson());
  EXPECT_EQ(j["animation"], "anim.yaml");
  EXPECT_EQ(j["frames"], 7);
  EXPECT_DOUBLE_EQ(j["duration_s"].get<double>(), 1.0);
  EXPECT_EQ(j["warps"].size(), 1u);
  EXPECT_EQ(j["warps"][0]["type"], "twist");
  ASSERT_EQ(j["lights"].size(), 1u);
  EXPECT_EQ(j["lights"][0]["position_m"], nlohmann::json::parse("[1.0, 0.5, 1.0]"));
  EXPECT_TRUE(j["state"]["camera"].is_null());
  EXPECT_GT(j["radius_m"].get<double>(), 0.05);
  // The state it names is the initial state, and reads back as it.
  const ViewState back = ParseViewState(j["state"].dump(), ViewState{}, scene.limits());
  EXPECT_EQ(back.width, 40);
  EXPECT_EQ(back.warp_amounts, std::vector<double>{1.0});
  EXPECT_FALSE(back.camera);
}

// Random states anywhere inside the parser's limits (cameras inside the object or 100 m away,
// 1° and 150° fields of view, 8 lights, every environment, warp amounts of ±2, every mode, k up
// to 16): each renders a finite picture or is refused with an InputError, never a crash.
TEST_F(ViewSceneTest, RandomStatesInsideTheLimitsRender) {
  ViewScene scene(Scan(), Anim());
  std::mt19937 rng(11);
  const auto u = [&](double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng);
  };
  const auto pick = [&](int n) { return int(rng() % uint32_t(n)); };
  const auto vec = [&](double r) { return Eigen::Vector3d(u(-r, r), u(-r, r), u(-r, r)); };
  int rendered = 0;
  for (int i = 0; i < 60; ++i) {
    ViewState s = scene.initial_state();
    s.time_s = u(0, scene.limits().duration_s);
    s.width = pick(4) == 0 ? kMaxSide : kMinSide + pick(120);
    s.height = kMinSide + pick(120);
    if (pick(3) > 0) {
      const double r = pick(2) ? 0.05 : kMaxCoordinate_m / 2;  // near (inside) or far
      ViewCamera c{vec(r), vec(0.1), {0, 0, 1}, pick(2) ? u(1, 150) : 150.0};
      if ((c.look_at_m - c.eye_m).norm() < 1e-3) c.look_at_m.x() += 0.01;
      if ((c.look_at_m - c.eye_m).normalized().cross(c.up).norm() < 1e-6) c.up = {0, 1, 0};
      s.camera = c;
    }
    if (pick(2)) {
      std::vector<ViewLight> lights(size_t(pick(kMaxLights + 1)));
      for (ViewLight& l : lights)
        l = {vec(pick(2) ? 0.2 : kMaxCoordinate_m / 2),
             Eigen::Vector3d(u(0, kMaxColor), u(0, 1), 0), u(0, kMaxIntensity)};
      s.lights = lights;
    }
    s.environment = {scene.limits().environments[size_t(pick(4))], u(-360, 360), u(0, 10)};
    for (double& a : s.warp_amounts) a = u(-kMaxAmount, kMaxAmount);
    s.preset = scene.limits().presets[size_t(pick(3))];
    s.mode = scene.limits().modes[size_t(pick(4))];
    s.k_views = pick(kMaxK + 1);
    s.k_lamps = pick(kMaxK + 1);
    s.exposure = u(-20, 20);
    // Through the parser, as the server takes it.
    const ViewState checked =
        ParseViewState(ViewStateToJson(s), scene.initial_state(), scene.limits());
    render::FrameStats stats;
    const Image image =
        scene.RenderImage(checked, pick(2) ? Quality::kDraft : Quality::kFull, &stats);
    for (float v : image.data) ASSERT_TRUE(std::isfinite(v)) << ViewStateToJson(s);
    EXPECT_EQ(stats.non_finite_pixels, 0) << ViewStateToJson(s);
    ++rendered;
  }
  EXPECT_EQ(rendered, 60);
}

TEST_F(ViewSceneTest, NoScanOrABadAnimationIsAnInputError) {
  EXPECT_THROW(ViewScene(*dir_ / "missing", ""), InputError);
  WriteFileAtomic(*dir_ / "bad.yaml", "fps: -1\n");
  EXPECT_THROW(ViewScene(Scan(), (*dir_ / "bad.yaml").string()), InputError);
}

TEST_F(ViewSceneTest, TheServerWithTheRendererRefusesHostileInput) {
  ViewScene scene(Scan(), Anim());
  ServerOptions o;
  o.timeout_s = 2;
  ViewServer server(scene, o);
  server.Start();
  testing::RunHostileChecks(server.port(), server.token(), o.max_clients);
  // And still renders.
  testing::RawConnection c(server.port());
  c.Send(testing::UpgradeRequest("/ws?token=" + server.token()));
  ASSERT_EQ(c.ReadResponse().status, 101);
  c.Send(testing::WsText(R"({"type":"render","seq":1,"quality":"full","state":{}})"));
  const auto m = testing::ReadWs(c);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->opcode, 2);
}

}  // namespace
}  // namespace srf::view
