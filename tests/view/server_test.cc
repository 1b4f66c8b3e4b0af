// srf view's server against a test frame source (no renderer): the protocol of docs/VIEWER.md,
// the last request winning, one render at a time, and the hostile-input checks. scripts/fuzz
// builds this file a second time with AddressSanitizer and UndefinedBehaviorSanitizer
// (view_server_sanitized, tests/fuzz/CMakeLists.txt) and runs it.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "tests/view/hostile.h"
#include "tests/view/raw_client.h"
#include "view/server.h"

namespace srf::view {
namespace {

using testing::Fetch;
using testing::RawConnection;
using testing::ReadWs;
using testing::UpgradeRequest;
using testing::WsText;

// Frames of a few bytes saying what they show, rendered in `delay_ms`; counts how many renders
// ever ran at once.
class TestSource final : public FrameSource {
 public:
  explicit TestSource(int delay_ms) : delay_ms_(delay_ms) {
    limits_.duration_s = 2;
    limits_.warp_layers = 1;
    limits_.environments = {"none", "sky"};
    limits_.presets = {"fast", "balanced", "best"};
    limits_.modes = {"color"};
    initial_.width = 64;
    initial_.height = 48;
    initial_.warp_amounts = {1};
  }
  const ViewLimits& limits() const override { return limits_; }
  const ViewState& initial_state() const override { return initial_; }
  std::string SceneJson() const override {
    return fmt::format(R"({{"state":{}}})", ViewStateToJson(initial_));
  }
  EncodedFrame Render(const ViewState& s, Quality q) override {
    const int now = ++in_flight_;
    max_in_flight_ = std::max(max_in_flight_.load(), now);
    std::this_thread::sleep_for(std::chrono::milliseconds(delay_ms_));
    EncodedFrame f;
    const auto size =
        q == Quality::kDraft ? DraftSize(s.width, s.height) : std::array{s.width, s.height};
    f.format = q == Quality::kDraft ? "jpeg" : "png";
    f.width = size[0];
    f.height = size[1];
    f.bytes = fmt::format("{}x{} t={}", f.width, f.height, s.time_s);
    --in_flight_;
    return f;
  }
  std::string Still(const ViewState& s, StillFormat f) override {
    return fmt::format("still {} {}x{}", f == StillFormat::kPng ? "png" : "exr", s.width, s.height);
  }
  std::string Key(const ViewState& s) override {
    return fmt::format("fps: 24  # t = {}\n", s.time_s);
  }
  int max_in_flight() const { return max_in_flight_; }

 private:
  int delay_ms_;
  ViewLimits limits_;
  ViewState initial_;
  std::atomic<int> in_flight_{0}, max_in_flight_{0};
};

struct Running {
  explicit Running(int delay_ms = 0) : source(delay_ms), server(source, Options()) {
    server.Start();
  }
  static ServerOptions Options() {
    ServerOptions o;
    o.timeout_s = 2;
    return o;
  }
  std::string T() const { return "?token=" + server.token(); }
  TestSource source;
  ViewServer server;
};

// The header and image of a frame message (uint32 LE length, JSON, bytes).
std::pair<nlohmann::json, std::string> SplitFrame(const std::string& m) {
  EXPECT_GE(m.size(), 4u);
  uint32_t n = 0;
  for (int i = 0; i < 4; ++i) n |= uint32_t(uint8_t(m[i])) << (8 * i);
  EXPECT_LE(4 + n, m.size());
  return {nlohmann::json::parse(m.substr(4, n)), m.substr(4 + n)};
}

TEST(ViewServer, ServesThePageTheSceneStillsAndKeys) {
  Running r;
  EXPECT_EQ(r.server.url().rfind("http://127.0.0.1:", 0), 0u) << r.server.url();
  EXPECT_EQ(r.server.token().size(), 32u);
  const int port = r.server.port();
  for (const char* page : {"/", "/app.js", "/style.css"}) {
    const auto res = Fetch(port, "GET", page + r.T());
    EXPECT_EQ(res.status, 200) << page;
    EXPECT_FALSE(res.body.empty()) << page;
  }
  const auto scene = Fetch(port, "GET", "/api/scene" + r.T());
  ASSERT_EQ(scene.status, 200);
  EXPECT_EQ(nlohmann::json::parse(scene.body)["state"]["width"], 64);
  const auto still = Fetch(port, "POST", "/api/still" + r.T() + "&format=exr", R"({"width":100})");
  EXPECT_EQ(still.status, 200);
  EXPECT_EQ(still.body, "still exr 100x48");
  EXPECT_NE(still.head.find("still.exr"), std::string::npos) << still.head;
  const auto key = Fetch(port, "POST", "/api/key" + r.T(), R"({"time_s":1.5})");
  EXPECT_EQ(key.status, 200);
  EXPECT_EQ(key.body, "fps: 24  # t = 1.5\n");
}

TEST(ViewServer, TheSocketAnswersEachRequestWithItsFrame) {
  Running r;
  RawConnection c(r.server.port());
  ASSERT_TRUE(c.Send(UpgradeRequest("/ws" + r.T())));
  ASSERT_EQ(c.ReadResponse().status, 101);
  c.Send(
      WsText(R"({"type":"render","seq":3,"quality":"draft","state":{"width":1000,"height":500}})"));
  const auto m = ReadWs(c);
  ASSERT_TRUE(m);
  EXPECT_EQ(m->opcode, 2);
  const auto [header, bytes] = SplitFrame(m->payload);
  EXPECT_EQ(header["seq"], 3);
  EXPECT_EQ(header["quality"], "draft");
  EXPECT_EQ(header["format"], "jpeg");
  // A draft keeps the aspect at a longer side of 256.
  EXPECT_EQ(header["width"], 256);
  EXPECT_EQ(header["height"], 128);
  EXPECT_EQ(bytes, "256x128 t=0");
}

// Twenty requests sent at once while each frame takes 100 ms: the newest always gets its frame,
// the ones that waited behind a newer one are dropped, and only one frame renders at a time.
TEST(ViewServer, TheLastRequestWins) {
  Running r(100);
  RawConnection c(r.server.port());
  ASSERT_TRUE(c.Send(UpgradeRequest("/ws" + r.T())));
  ASSERT_EQ(c.ReadResponse().status, 101);
  std::string burst;
  for (int i = 1; i <= 20; ++i)
    burst +=
        WsText(fmt::format(R"({{"type":"render","seq":{},"state":{{"time_s":{}}}}})", i, i * 0.05));
  c.Send(burst);
  std::vector<int64_t> seqs;
  while (seqs.empty() || seqs.back() != 20) {
    const auto m = ReadWs(c, 10);
    ASSERT_TRUE(m) << "frames so far: " << seqs.size();
    seqs.push_back(SplitFrame(m->payload).first["seq"].get<int64_t>());
  }
  EXPECT_LT(seqs.size(), 5u) << "stale frames were rendered";
  EXPECT_TRUE(std::is_sorted(seqs.begin(), seqs.end()));
  EXPECT_EQ(r.server.counters().dropped, 20 - int64_t(seqs.size()));
  EXPECT_EQ(r.source.max_in_flight(), 1);
}

TEST(ViewServer, ASilentClientIsDroppedAfterTheTimeout) {
  Running r;
  RawConnection c(r.server.port());
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(c.ReadSome(16, 10), "");  // closed by the server, not by the 10 s wait
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(8));
}

TEST(ViewServer, RefusesHostileInputAndGoesOn) {
  Running r;
  testing::RunHostileChecks(r.server.port(), r.server.token(), 8);
  EXPECT_GT(r.server.counters().refused, 50);
  // Every socket the checks opened is let go once its client has gone.
  for (int i = 0; i < 100 && r.server.counters().clients > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  EXPECT_EQ(r.server.counters().clients, 0);
}

TEST(ViewServer, AnAddressInUseIsAnError) {
  Running r;
  ServerOptions o;
  o.port = r.server.port();
  TestSource source(0);
  ViewServer second(source, o);
  EXPECT_THROW(second.Start(), RuntimeError);
  o.address = "not-an-address";
  ViewServer third(source, o);
  EXPECT_THROW(third.Start(), InputError);
}

}  // namespace
}  // namespace srf::view
