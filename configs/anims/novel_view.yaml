# A novel view and a novel light, not deformed: the eye halfway between two captured cameras'
# elevations and two table steps (15 degrees of azimuth on the small rig), with captured view 1's
# intrinsics, under a point light where no capture lamp stood. `srf sim score SCAN --anim
# configs/anims/novel_view.yaml` measures the view and lamp interpolation alone.
frames: 1
camera:
  view: 1
  keys:
    - {time_s: 0, eye_m: [0.860, 0.230, 0.535], look_at_m: [0, 0, 0.1], up: [0, 0, 1]}
lights:
  - {type: point, position_m: [0.9, -0.7, 1.1]}
