# A glass mug after the paper's Fig. 14: a refractive, slightly green glass with a handle, a red
# glossy ball standing inside it, on the doll's wooden base. What no surface model captures: the
# renderer must reproduce it from the captured images alone. Acq frame, metres, z up.
# Schema: sim/scene.h; the dielectric model: sim/material.h and sim/tracer.h.
scene:
  name: mug
  backdrop_radiance: 0.01
  backlight_radiance: 2.0
  backlight_distance_m: 0.3
  lamp_intensity: 4.0
parts:
  - name: base
    pose: {translation_m: [0, 0, 0.01]}
    shapes: [{type: cylinder, radius_m: 0.07, height_m: 0.02}]
    material:
      diffuse: {texture: wood, a: [0.55, 0.35, 0.18], b: [0.33, 0.19, 0.08], scale_m: 0.006}
      specular: {model: blinn_phong, ks: 0.15, exponent: 60}
  - name: glass
    pose: {translation_m: [0, 0, 0.07]}
    shapes:
      - {type: cup, radius_m: 0.04, inner_radius_m: 0.036, height_m: 0.1, floor_m: 0.008}
    material: {dielectric: {ior: 1.5, absorption_per_m: [1.5, 0.4, 1.2]}}
  # A ring standing on the wall's outside, 2 mm into the glass (the same glass: no interface
  # where they meet).
  - name: handle
    pose: {translation_m: [0.068, 0, 0.075], rotation_deg: [90, 0, 0]}
    shapes: [{type: torus, major_radius_m: 0.025, minor_radius_m: 0.005}]
    material: {dielectric: {ior: 1.5, absorption_per_m: [1.5, 0.4, 1.2]}}
  - name: ball
    pose: {translation_m: [0, 0, 0.048]}
    shapes: [{type: sphere, radius_m: 0.02}]
    material:
      diffuse: [0.70, 0.08, 0.06]
      specular: {model: blinn_phong, ks: 0.2, exponent: 80}
