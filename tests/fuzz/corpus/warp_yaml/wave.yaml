# The paper's Fig. 13 wave on the doll: a sinusoidal warp of 5% of the doll's height (0.23 m),
# travelling up the body over two seconds. A later key keeps what it does not name.
warps:
  - type: sinusoidal
    keys:
      - {time_s: 0, displacement_axis: [1, 0, 0], along_axis: [0, 0, 1], amplitude_m: 0.0115,
         wavelength_m: 0.12, phase_deg: 0}
      - {time_s: 2, phase_deg: 360}
