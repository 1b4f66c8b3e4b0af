#pragma once
// What one frame of `srf view` shows, as the page sends it (docs/VIEWER.md, "The state"), and the
// parser of the client's messages. Every value from the client is checked here for type,
// finiteness and range before anything is allocated or rendered from it: the server trusts only
// what ParseViewState and ParseRenderRequest return. Errors are InputErrors whose field is the
// JSON path ("state.lights[0].intensity") and whose text says what was expected.
//
//   ViewLimits limits = ...;                 // from the scene: duration, warp layers, lists
//   RenderRequest r = ParseRenderRequest(text, initial_state, limits);

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

namespace srf::view {

// Bounds of every request (docs/VIEWER.md, "Safety").
inline constexpr int kMinSide = 16;
inline constexpr int kMaxSide = 1024;
inline constexpr int kMaxLights = 8;
inline constexpr int kMaxK = 16;
inline constexpr int kDraftSide = 256;             // a draft frame's longer side at most
inline constexpr size_t kMaxMessageBytes = 65536;  // request bodies and socket messages
inline constexpr double kMaxCoordinate_m = 100;
inline constexpr double kMaxIntensity = 1000;
inline constexpr double kMaxColor = 100;
inline constexpr double kMaxAmount = 2;

struct ViewCamera {
  Eigen::Vector3d eye_m = Eigen::Vector3d::Zero(), look_at_m = Eigen::Vector3d::Zero(),
                  up = Eigen::Vector3d::UnitZ();
  double fov_deg = 30;  // horizontal
};

struct ViewLight {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d color = Eigen::Vector3d::Ones();
  double intensity = 1;  // 1 = a capture lamp (render/lights.h)
};

struct ViewEnvironment {
  std::string name = "none";
  double rotation_deg = 0;
  double intensity = 1;
};

struct ViewState {
  double time_s = 0;
  int width = 0, height = 0;
  std::optional<ViewCamera> camera;              // absent: the animation's
  std::optional<std::vector<ViewLight>> lights;  // absent: the animation's
  ViewEnvironment environment;
  std::vector<double> warp_amounts;  // one per warp layer
  std::string preset = "balanced";
  int k_views = 0, k_lamps = 0;  // 0: the preset's
  std::string mode = "color";
  double exposure = 0;
};

// What a state is checked against.
struct ViewLimits {
  double duration_s = 0;
  int warp_layers = 0;
  std::vector<std::string> environments, presets, modes;
};

enum class Quality { kDraft, kFull };

struct RenderRequest {
  int64_t seq = 0;
  Quality quality = Quality::kFull;
  ViewState state;
};

// A state from JSON text: the keys present replace those of `base` (docs/VIEWER.md). InputError
// (file "<state>") for malformed JSON, unknown keys, wrong types and values out of range.
ViewState ParseViewState(std::string_view json_text, const ViewState& base,
                         const ViewLimits& limits);
// {"type": "render", "seq", "quality", "state"}: InputError (file "<message>") as above. When
// the message is an object with an integer seq, *seq is set even if the rest fails, so the
// error can name the request.
RenderRequest ParseRenderRequest(std::string_view json_text, const ViewState& base,
                                 const ViewLimits& limits, std::optional<int64_t>* seq = nullptr);

// The state as JSON (the scene's initial state; the inverse of ParseViewState on a valid state).
std::string ViewStateToJson(const ViewState& state);

// The draft size of a frame: the longer side at most kDraftSide, the aspect kept (each side at
// least kMinSide).
std::array<int, 2> DraftSize(int width, int height);

// A random token of 32 hexadecimal digits (std::random_device, the system's random source).
std::string MakeToken();
// Constant-time comparison of a received token with the server's.
bool TokenMatches(std::string_view received, std::string_view token);
// The value of `key` in a request target's query ("/api/still?token=ab&format=png"), percent
// decoding not applied (tokens and formats are plain); nullopt when absent.
std::optional<std::string_view> QueryParameter(std::string_view target, std::string_view key);
// The target's path, without the query.
std::string_view TargetPath(std::string_view target);

}  // namespace srf::view
