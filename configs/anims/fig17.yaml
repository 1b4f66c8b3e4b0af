# After the paper's Fig. 17: the doll bends forward and back and twists about its spine while
# three coloured point lights circle it at different heights; the camera holds still.
# Light intensities are in capture lamps (render/lights.h); the schema is in docs/FORMATS.md.
fps: 24
frames: 48
camera:
  width: 512
  height: 512
  fov_deg: 16
  keys:
    - {time_s: 0, eye_m: [1.0, 0.25, 0.4], look_at_m: [0, 0, 0.11], up: [0, 0, 1]}
lights:
  - type: point
    keys:
      - {time_s: 0, position_m: [1.2, 0.0, 0.9], color: [1.0, 0.3, 0.2], intensity: 1.2}
      - {time_s: 0.5, position_m: [0.0, 1.2, 0.9]}
      - {time_s: 1.0, position_m: [-1.2, 0.0, 0.9]}
      - {time_s: 1.5, position_m: [0.0, -1.2, 0.9]}
      - {time_s: 2.0, position_m: [1.2, 0.0, 0.9]}
  - type: point
    keys:
      - {time_s: 0, position_m: [0.0, -1.0, 0.3], color: [0.2, 1.0, 0.35], intensity: 1.0}
      - {time_s: 0.67, position_m: [0.87, 0.5, 0.3]}
      - {time_s: 1.33, position_m: [-0.87, 0.5, 0.3]}
      - {time_s: 2.0, position_m: [0.0, -1.0, 0.3]}
  - type: point
    keys:
      - {time_s: 0, position_m: [0.6, 0.8, 1.4], color: [0.25, 0.35, 1.0], intensity: 1.0}
      - {time_s: 1.0, position_m: [0.8, -0.6, 1.4]}
      - {time_s: 2.0, position_m: [0.6, 0.8, 1.4]}
warps:
  - type: bend
    interpolation: smoothstep
    keys:
      - {time_s: 0, center_m: [0, 0, 0.0], axis: [0, 0, 1], toward: [1, 0, 0],
         angle_deg_per_m: 0}
      - {time_s: 0.5, angle_deg_per_m: 260}
      - {time_s: 1.5, angle_deg_per_m: -260}
      - {time_s: 2.0, angle_deg_per_m: 0}
  - type: twist
    interpolation: smoothstep
    keys:
      - {time_s: 0, center_m: [0, 0, 0], axis: [0, 0, 1], angle_deg_per_m: 0}
      - {time_s: 1.0, angle_deg_per_m: 170}
      - {time_s: 2.0, angle_deg_per_m: 0}
