# The glass mug of configs/scenes/mug.yaml (rig configs/rigs/sim-mug.yaml) bends to one side and
# back while a warm point light circles it and a cool one stays behind it; the camera holds still.
# After the paper's Fig. 14, where a glass mug is rendered relit and deformed from its captured
# images alone. Light intensities are in capture lamps (render/lights.h); the schema is in
# docs/FORMATS.md.
fps: 24
frames: 24
camera:
  width: 256
  height: 256
  fov_deg: 20
  keys:
    - {time_s: 0, eye_m: [0.9, 0.3, 0.45], look_at_m: [0, 0, 0.08], up: [0, 0, 1]}
lights:
  - type: point
    keys:
      - {time_s: 0, position_m: [1.2, 0.0, 0.9], color: [1.0, 0.8, 0.6], intensity: 1.2}
      - {time_s: 0.5, position_m: [0.0, 1.2, 0.9]}
      - {time_s: 1.0, position_m: [-1.2, 0.0, 0.9]}
  - type: point
    keys:
      - {time_s: 0, position_m: [-1.0, -0.4, 0.5], color: [0.5, 0.7, 1.0], intensity: 0.8}
warps:
  - type: bend
    interpolation: smoothstep
    keys:
      - {time_s: 0, center_m: [0, 0, 0.02], axis: [0, 0, 1], toward: [0, 1, 0],
         angle_deg_per_m: 0}
      - {time_s: 0.5, angle_deg_per_m: 300}
      - {time_s: 1.0, angle_deg_per_m: 0}
