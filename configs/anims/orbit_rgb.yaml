# The doll as in the paper's Fig. 13: lit by three coloured point lights from static positions,
# the sinusoidal wave travelling up the body while the camera swings a quarter turn around it.
# Light intensities are in capture lamps (render/lights.h); the schema is in docs/FORMATS.md.
fps: 24
camera:
  width: 512
  height: 512
  fov_deg: 16
  keys:
    - {time_s: 0, eye_m: [1.0, 0.0, 0.35], look_at_m: [0, 0, 0.11], up: [0, 0, 1]}
    - {time_s: 1, eye_m: [0.707, 0.707, 0.35]}
    - {time_s: 2, eye_m: [0.0, 1.0, 0.35]}
lights:
  - {type: point, position_m: [1.2, -0.6, 0.9], color: [1.0, 0.25, 0.2]}
  - {type: point, position_m: [0.9, 0.9, 1.2], color: [0.2, 1.0, 0.3]}
  - {type: point, position_m: [-0.4, 1.2, 0.6], color: [0.25, 0.3, 1.0]}
warps:
  - type: sinusoidal
    keys:
      - {time_s: 0, displacement_axis: [1, 0, 0], along_axis: [0, 0, 1], amplitude_m: 0.0115,
         wavelength_m: 0.12, phase_deg: 0}
      - {time_s: 2, phase_deg: 360}
