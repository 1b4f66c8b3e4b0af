#pragma once
// An animation file (configs/anims/*.yaml): the camera path, the lights and the warp stack, all
// keyed over time. Every section is optional; the warp stack is core/warp.h's `warps:` list, so a
// file that holds only `warps:` (configs/anims/wave.yaml) is an animation seen from captured view
// 0 under its first capture lamp.
//
//   fps: 24                  # frame i is at time i / fps
//   frames: 49               # default: the last key time · fps + 1
//   camera:
//     view: 0                # start from a captured view: its intrinsics and pose [0]
//     width: 512             # output size [the view's]; the view's focal length scales with it
//     height: 512
//     fov_deg: 30            # horizontal field of view, replaces the view's focal length
//     keys:                  # the path [the view's pose]; linear between keys, held outside
//       - {time_s: 0, eye_m: [0.8, 0, 0.3], look_at_m: [0, 0, 0.1], up: [0, 0, 1]}
//   lights:                  # [one point light at capture lamp 0 of the view's table step]
//     - type: point          # point | directional | environment
//       keys:                # or the key fields directly, without keys
//         - {time_s: 0, position_m: [1, 0, 1], color: [1, 0.2, 0.2], intensity: 1}
//     - type: directional
//       direction: [0, 0, 1] # towards the light
//     - type: environment
//       file: sky.exr        # lat-long, relative to the animation file (render/lights.h)
//       rows: 12
//       threshold: 0.001
//       keys: [{time_s: 0, rotation_deg: 0}, {time_s: 2, rotation_deg: 90}]
//   warps: [...]             # core/warp.h
//
// Light units are those of render/lights.h (1 = a capture lamp). Unknown keys, wrong types and
// bad values are InputErrors naming the file, the key and its line.

#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "core/calibrated_rig.h"
#include "core/warp.h"
#include "render/frame_renderer.h"
#include "render/lights.h"

namespace srf::render {

struct CameraKey {
  double time_s = 0;
  Eigen::Vector3d eye_m, look_at_m, up = Eigen::Vector3d::UnitZ();
};

struct AnimationCamera {
  int view = 0;
  int width = 0, height = 0;  // 0: the view's
  double fov_deg = 0;         // 0: the view's focal length
  std::vector<CameraKey> keys;
};

struct Animation {
  std::string file;
  double fps = 24;
  int frames = 1;
  AnimationCamera camera;
  std::optional<LightRig> lights;  // absent: the default light
  WarpStack warps;

  double TimeOfFrame(int i) const { return i / fps; }
  // The frame camera at time t (InputError naming the file when camera.view is not in the rig).
  FrameCamera CameraAt(double time_s, const CalibratedRig& rig) const;
  // The lights, or the default light for this rig.
  LightRig Lights(const CalibratedRig& rig) const;
  bool WarpStillBetween(double a_s, double b_s) const;
  bool CameraStillBetween(double a_s, double b_s) const;
  // The frame at time t, with the reuse hints against the time `previous_s` (none when < 0).
  FrameSpec Frame(double time_s, double previous_s, const CalibratedRig& rig,
                  const LightRig& lights) const;
};

// A lens at another image size: focal lengths scale with the width, the principal point with
// each side (pixel centres kept). `srf view` takes the animation's camera to its sizes this way.
CameraIntrinsics LensAtSize(const CameraIntrinsics& k, int width, int height);

Animation LoadAnimation(const std::string& file);
// The same from text; `file` names it in errors and anchors relative paths.
Animation ParseAnimation(const std::string& text, const std::string& file);

}  // namespace srf::render
