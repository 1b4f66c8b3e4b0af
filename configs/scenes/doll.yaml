# The reference doll (after the paper's Figs. 12, 13, 17): a wooden base, a fabric skirt,
# a body, a ribbon belt and a braid with anisotropic gloss, a head, and two arms as separate
# parts, each posed at its shoulder so a skinning warp can lift it. Acq frame, metres, z up.
# Schema: sim/scene.h.
scene:
  name: doll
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
  - name: skirt
    pose: {translation_m: [0, 0, 0.065]}
    shapes: [{type: ellipsoid, radii_m: [0.055, 0.055, 0.05]}]
    material:
      diffuse: {texture: stripes, a: [0.70, 0.14, 0.14], b: [0.90, 0.85, 0.70], scale_m: 0.012}
  - name: body
    pose: {translation_m: [0, 0, 0.135]}
    shapes: [{type: ellipsoid, radii_m: [0.024, 0.02, 0.04]}]
    material:
      diffuse: {texture: checker, a: [0.80, 0.75, 0.60], b: [0.65, 0.60, 0.45], scale_m: 0.008}
      specular: {model: blinn_phong, ks: 0.05, exponent: 20}
  - name: ribbon
    pose: {translation_m: [0, 0, 0.108]}
    shapes: [{type: torus, major_radius_m: 0.026, minor_radius_m: 0.005}]
    material:
      diffuse: [0.10, 0.18, 0.50]
      specular: {model: ward, ks: 0.35, alpha_x: 0.08, alpha_y: 0.30, tangent: circumferential}
  - name: head
    pose: {translation_m: [0, 0, 0.2]}
    shapes: [{type: sphere, radius_m: 0.025}]
    material:
      diffuse: [0.85, 0.65, 0.55]
      specular: {model: blinn_phong, ks: 0.04, exponent: 10}
  - name: braid
    pose: {translation_m: [-0.022, 0, 0.17], rotation_deg: [0, -10, 0]}
    shapes:
      - {type: cylinder, radius_m: 0.006, height_m: 0.06}
      - {type: sphere, radius_m: 0.0075, pose: {translation_m: [0, 0, -0.032]}}
    material:
      diffuse: [0.25, 0.15, 0.05]
      specular: {model: ward, ks: 0.40, alpha_x: 0.06, alpha_y: 0.25, tangent: [0, 0, 1]}
  - name: arm_left
    pose: {translation_m: [0, 0.022, 0.16], rotation_deg: [15, 0, 0]}
    shapes:
      - {type: cylinder, radius_m: 0.007, height_m: 0.06, pose: {translation_m: [0, 0, -0.03]}}
      - {type: sphere, radius_m: 0.009, pose: {translation_m: [0, 0, -0.065]}}
    material:
      diffuse: [0.85, 0.65, 0.55]
      specular: {model: blinn_phong, ks: 0.04, exponent: 10}
  - name: arm_right
    pose: {translation_m: [0, -0.022, 0.16], rotation_deg: [-15, 0, 0]}
    shapes:
      - {type: cylinder, radius_m: 0.007, height_m: 0.06, pose: {translation_m: [0, 0, -0.03]}}
      - {type: sphere, radius_m: 0.009, pose: {translation_m: [0, 0, -0.065]}}
    material:
      diffuse: [0.85, 0.65, 0.55]
      specular: {model: blinn_phong, ks: 0.04, exponent: 10}
