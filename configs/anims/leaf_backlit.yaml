# The translucent leaf of configs/scenes/leaf.yaml (rig configs/rigs/sim-leaf.yaml) seen from its
# front while a warm light behind it shows through (diffuse transmission) and a dim cool light
# from the front fades in; the leaf bends back and forth on its stem. Light intensities are in
# capture lamps (render/lights.h); the schema is in docs/FORMATS.md.
fps: 24
frames: 24
camera:
  width: 256
  height: 256
  fov_deg: 22
  keys:
    - {time_s: 0, eye_m: [0.25, -0.9, 0.55], look_at_m: [0, 0, 0.12], up: [0, 0, 1]}
lights:
  - type: point
    keys:
      - {time_s: 0, position_m: [0.3, 1.2, 0.1], color: [1.0, 0.85, 0.6], intensity: 1.5}
      - {time_s: 1.0, position_m: [-0.3, 1.2, 0.1]}
  - type: point
    keys:
      - {time_s: 0, position_m: [0.5, -1.2, 0.9], color: [0.6, 0.7, 1.0], intensity: 0.0}
      - {time_s: 1.0, intensity: 0.6}
warps:
  - type: bend
    interpolation: smoothstep
    keys:
      - {time_s: 0, center_m: [0, 0, 0.02], axis: [0, 0, 1], toward: [0, 1, 0],
         angle_deg_per_m: 0}
      - {time_s: 0.5, angle_deg_per_m: 200}
      - {time_s: 1.0, angle_deg_per_m: 0}
