#pragma once
// The frame source of `srf view`: a scan and an animation rendered by srfkit's renderer
// (render/frame_renderer.h) for the states the page sends (view/view_state.h).
//
// A state becomes the FrameSpec of render/animation.h: where it leaves camera or lights to the
// animation (null), they are the animation's at the state's time, exactly as `srf render --frame
// T` takes them, so the initial state's full frame is `srf render`'s still.png byte for byte.
// Draft frames are rendered with the fast preset at DraftSize and sent as JPEG (quality 85);
// full frames with the state's preset at its size, as PNG.
//
// The environment maps are made here, not read: "sky" (a blue sky over a dark ground with a
// sun), "studio" (two soft boxes and a top light on black), "sunset" (a warm horizon), each
// 128 × 64 lat-long, scaled so that Σ luminance · ΔΩ = 1 (about a capture lamp's irradiance at
// the object's centre), then sampled as render/lights.h samples an environment file.

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/fs.h"
#include "render/animation.h"
#include "render/frame_renderer.h"
#include "view/server.h"

namespace srf::view {

class ViewScene final : public FrameSource {
 public:
  // InputError naming the file for a scan or animation that cannot be read; `animation` "" is
  // the default animation (captured view 0 under its first lamp, no warp).
  ViewScene(const fs::path& scan, const std::string& animation);
  ~ViewScene() override;

  const ViewLimits& limits() const override { return limits_; }
  const ViewState& initial_state() const override { return initial_; }
  std::string SceneJson() const override { return scene_json_; }
  EncodedFrame Render(const ViewState& state, Quality quality) override;
  std::string Still(const ViewState& state, StillFormat format) override;
  std::string Key(const ViewState& state) override;

  // The frame of a state at a size (the draft's or the state's).
  render::FrameSpec Spec(const ViewState& state, int width, int height) const;
  // The render options of a state at a quality: the preset (fast for drafts), k and mode.
  render::RenderOptions Options(const ViewState& state, Quality quality) const;
  // The state rendered, linear RGB.
  Image RenderImage(const ViewState& state, Quality quality, render::FrameStats* stats);

 private:
  render::FrameRenderer& RendererFor(const render::RenderOptions& options);
  std::string MakeSceneJson() const;

  fs::path scan_;
  std::string animation_name_;
  render::RenderScene scene_;
  render::Animation animation_;
  render::LightRig lights_;
  double exposure_ = 0;
  ViewLimits limits_;
  ViewState initial_;
  std::map<std::string, std::shared_ptr<const render::EnvironmentSamples>> environments_;
  // Renderers by their options (OptionsToJson), the most recently used last; at most a few.
  std::vector<std::pair<std::string, std::unique_ptr<render::FrameRenderer>>> renderers_;
  std::string scene_json_;
};

// The built-in environment maps by name ("sky", "studio", "sunset"), lat-long RGB.
Image BuiltInEnvironment(const std::string& name);

}  // namespace srf::view
