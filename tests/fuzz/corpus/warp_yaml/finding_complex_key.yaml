warps:
  - type: rigid
    rotation_axis: [0, 0, 1]
    rotation_deg: 30
    translation_m: [0.1, 0, 0]
  - type: affine
    matrix: [1, 0.2, 0, 0, 1, 0, 0, 0, 1]
  - type: sinusoidal
    amplitude_m: 0.01
    wavelength_m: 0.2
    phase_deg: 90
  - type: bend
    angle_deg_per_m: 45
  - type: twist
    interpolation: catmull_rom
    keys:
      - {time_s: 0, angle_deg_per_m: 0}
      - {time_s: 1, angle_deg_per_m: 90, axis: [0, 0.1, 1]}
      - {time_s: 2}
? - type: taper
    rate_per_m: 0.5
  - type: stretch
    scale: [2, 1, 1]
    inner_radius_m: 0.1
    outer_radius_m: 0.3
  - type: lattice
    origin_m: [-1, -1, -1]
    size_m: [2, 2, 2]
    divisions: [1, 1, 1]
    displacements_m: [[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0.1]]
  - type: skinning
    keys:
      - time_s: 0
        bones:
          - {name: torso, length_m: 0.4, falloff_m: 0.1, rest: {translation_m: [0, 0, 0]}}
          - name: arm
            lengt the doll: a sinusoidal warp of 5% of the doll1s height (0.23 m),
# travelling up the body over two seconds. A later key keeps what it does e_s: 1
        bones:
          - {}
          - posed: {rotation_axis: [0, 1, 0], rotation_deg: 30, translation_m: [0.1, 0, 0.4]}
