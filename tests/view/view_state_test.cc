// The parser of srf view's requests (view/view_state.h): what it keeps, what it names in its
// errors, and the small parts of the server's request handling.

#include <gtest/gtest.h>

#include "core/error.h"
#include "view/view_state.h"

namespace srf::view {
namespace {

ViewLimits Limits() {
  ViewLimits l;
  l.duration_s = 2;
  l.warp_layers = 2;
  l.environments = {"none", "sky"};
  l.presets = {"fast", "balanced"};
  l.modes = {"color", "lamp_field"};
  return l;
}

ViewState Base() {
  ViewState s;
  s.width = 256;
  s.height = 200;
  s.warp_amounts = {1, 1};
  return s;
}

// The error's field for a state, or "" when it parses.
std::string FieldOfError(const std::string& text) {
  try {
    ParseViewState(text, Base(), Limits());
    return "";
  } catch (const InputError& e) {
    return e.field();
  }
}

TEST(ViewState, KeysPresentReplaceTheBaseOthersStay) {
  const ViewState s = ParseViewState(
      R"({"time_s": 1.5, "lights": [{"position_m": [1, 2, 3]}], "warp_amounts": [0.5, -2],
          "mode": "lamp_field", "environment": {"name": "sky"}})",
      Base(), Limits());
  EXPECT_EQ(s.time_s, 1.5);
  EXPECT_EQ(s.width, 256);
  EXPECT_EQ(s.height, 200);
  ASSERT_TRUE(s.lights);
  ASSERT_EQ(s.lights->size(), 1u);
  EXPECT_EQ((*s.lights)[0].position_m, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ((*s.lights)[0].intensity, 1);
  EXPECT_EQ(s.warp_amounts, (std::vector<double>{0.5, -2}));
  EXPECT_EQ(s.mode, "lamp_field");
  EXPECT_EQ(s.environment.name, "sky");
  EXPECT_EQ(s.environment.intensity, 1);
  EXPECT_FALSE(s.camera);
  // null gives the animation's camera and lights back.
  ViewState b = s;
  b.camera = ViewCamera{{1, 0, 0}, {0, 0, 0}, {0, 0, 1}, 30};
  const ViewState n = ParseViewState(R"({"camera": null, "lights": null})", b, Limits());
  EXPECT_FALSE(n.camera);
  EXPECT_FALSE(n.lights);
}

TEST(ViewState, ErrorsNameTheField) {
  EXPECT_EQ(FieldOfError(R"({"lights": [{}, {"intensity": 2000}]})"), "lights[1].intensity");
  EXPECT_EQ(FieldOfError(R"({"camera": {"eye_m": [0, 0, "x"], "look_at_m": [0, 0, 1],
                                        "up": [0, 1, 0], "fov_deg": 30}})"),
            "camera.eye_m[2]");
  EXPECT_EQ(FieldOfError(R"({"warp_amounts": [1]})"), "warp_amounts");
  EXPECT_EQ(FieldOfError(R"({"environment": {"name": "moon"}})"), "environment.name");
  EXPECT_EQ(FieldOfError(R"({"extra": 1})"), "extra");
  EXPECT_EQ(FieldOfError(R"({"time_s": 2.0000001})"), "time_s");
  EXPECT_EQ(FieldOfError(R"({"time_s": 2})"), "");
  try {
    ParseViewState(R"({"width": 4096})", Base(), Limits());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("an integer in [16, 1024], got 4096"), std::string::npos)
        << e.what();
  }
}

TEST(ViewState, RenderRequestsAndTheirSeq) {
  const RenderRequest r = ParseRenderRequest(
      R"({"type": "render", "seq": 12, "quality": "draft", "state": {"time_s": 1}})", Base(),
      Limits());
  EXPECT_EQ(r.seq, 12);
  EXPECT_EQ(r.quality, Quality::kDraft);
  EXPECT_EQ(r.state.time_s, 1);
  std::optional<int64_t> seq;
  EXPECT_THROW(ParseRenderRequest(R"({"type": "render", "seq": 5, "state": {"width": 0}})", Base(),
                                  Limits(), &seq),
               InputError);
  EXPECT_EQ(seq, 5) << "the error can name the request";
}

TEST(ViewState, TheInitialStateReadsBackAsItIs) {
  ViewState s = Base();
  s.camera = ViewCamera{{1, 0.5, 0.25}, {0, 0, 0.1}, {0, 0, 1}, 22.5};
  s.lights = std::vector<ViewLight>{{{1, 1, 1}, {1, 0.5, 0}, 3}};
  s.exposure = -8.25;
  const ViewState back = ParseViewState(ViewStateToJson(s), ViewState{}, Limits());
  EXPECT_EQ(back.width, s.width);
  EXPECT_EQ(back.camera->eye_m, s.camera->eye_m);
  EXPECT_EQ(back.camera->fov_deg, 22.5);
  EXPECT_EQ((*back.lights)[0].color, Eigen::Vector3d(1, 0.5, 0));
  EXPECT_EQ(back.exposure, -8.25);
  EXPECT_EQ(back.warp_amounts, s.warp_amounts);
}

TEST(ViewState, DraftSizeTokensAndQueries) {
  EXPECT_EQ(DraftSize(512, 512), (std::array{256, 256}));
  EXPECT_EQ(DraftSize(1024, 128), (std::array{256, 32}));
  EXPECT_EQ(DraftSize(1024, 16), (std::array{256, 16}));
  EXPECT_EQ(DraftSize(200, 100), (std::array{200, 100}));
  const std::string t = MakeToken();
  EXPECT_EQ(t.size(), 32u);
  EXPECT_EQ(t.find_first_not_of("0123456789abcdef"), std::string::npos);
  EXPECT_NE(t, MakeToken());
  EXPECT_TRUE(TokenMatches(t, t));
  EXPECT_FALSE(TokenMatches(t.substr(0, 31), t));
  EXPECT_FALSE(TokenMatches(t + "a", t));
  EXPECT_EQ(QueryParameter("/api/still?format=png&token=ab", "token"), "ab");
  EXPECT_EQ(QueryParameter("/api/still?tokens=ab", "token"), std::nullopt);
  EXPECT_EQ(QueryParameter("/?token", "token"), "");
  EXPECT_EQ(QueryParameter("/", "token"), std::nullopt);
  EXPECT_EQ(TargetPath("/ws?token=x"), "/ws");
}

}  // namespace
}  // namespace srf::view
