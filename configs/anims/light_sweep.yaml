# A white point light sweeps 180 degrees of azimuth past the still camera while it rises from 10
# to 50 degrees of elevation, at 1.2 m: it crosses many capture lamp directions, so a renderer that
# picks one lamp per view shows popping (the contact sheet of `srf render` shows it frame by frame).
# The camera is fig17's; no warp. Light intensity is in capture lamps (render/lights.h).
fps: 12
frames: 24
camera:
  width: 384
  height: 384
  fov_deg: 16
  keys:
    - {time_s: 0, eye_m: [1.0, 0.25, 0.4], look_at_m: [0, 0, 0.11], up: [0, 0, 1]}
lights:
  - type: point
    keys:
      - {time_s: 0, position_m: [0.287, -1.146, 0.318], color: [1.0, 1.0, 1.0], intensity: 1.0}
      - {time_s: 0.333, position_m: [0.799, -0.826, 0.454]}
      - {time_s: 0.667, position_m: [1.059, -0.303, 0.585]}
      - {time_s: 1, position_m: [1.008, 0.252, 0.710]}
      - {time_s: 1.33, position_m: [0.692, 0.669, 0.827]}
      - {time_s: 1.67, position_m: [0.240, 0.839, 0.933]}
      - {time_s: 2, position_m: [-0.187, 0.748, 1.029]}
