# A translucent leaf on a stem: light from behind shows through it (diffuse transmission), the
# case where a reflectance field holds what a BRDF cannot. Acq frame, metres, z up.
# Schema: sim/scene.h; the translucent model: sim/material.h.
scene:
  name: leaf
  backdrop_radiance: 0.01
  backlight_radiance: 2.0
  lamp_intensity: 4.0
parts:
  - name: base
    pose: {translation_m: [0, 0, 0.01]}
    shapes: [{type: cylinder, radius_m: 0.07, height_m: 0.02}]
    material:
      diffuse: {texture: wood, a: [0.55, 0.35, 0.18], b: [0.33, 0.19, 0.08], scale_m: 0.006}
      specular: {model: blinn_phong, ks: 0.15, exponent: 60}
  - name: stem
    pose: {translation_m: [0, 0, 0.07]}
    shapes: [{type: cylinder, radius_m: 0.003, height_m: 0.1}]
    material: {diffuse: [0.25, 0.35, 0.1]}
  # 2 mm thick, tilted 50 degrees about x so that most cameras see its face.
  - name: leaf
    pose: {translation_m: [0, 0, 0.15], rotation_deg: [50, 0, 0]}
    shapes: [{type: ellipsoid, radii_m: [0.045, 0.065, 0.001]}]
    material:
      diffuse: {texture: stripes, a: [0.10, 0.22, 0.05], b: [0.06, 0.14, 0.03], scale_m: 0.01}
      transmission: [0.15, 0.45, 0.08]
      specular: {model: blinn_phong, ks: 0.05, exponent: 30}
