# The Stanford bunny as Debian ships it (package opencv-doc, read in place, not copied here),
# standing on a wooden base. The file is y-up; fit_height_m scales it and stands it on z = 0.
scene:
  name: bunny
  backdrop_radiance: 0.01
  backlight_radiance: 2.0
  lamp_intensity: 4.0
parts:
  - name: base
    pose: {translation_m: [0, 0, -0.005]}
    shapes: [{type: cylinder, radius_m: 0.09, height_m: 0.01}]
    material:
      diffuse: {texture: wood, a: [0.55, 0.35, 0.18], b: [0.33, 0.19, 0.08], scale_m: 0.006}
      specular: {model: blinn_phong, ks: 0.15, exponent: 60}
  - name: bunny
    shapes:
      - type: mesh
        file: /usr/share/doc/opencv-doc/examples/viz/data/bunny.ply
        up_axis: y
        fit_height_m: 0.18
    material:
      diffuse: [0.70, 0.66, 0.60]
      specular: {model: blinn_phong, ks: 0.10, exponent: 30}
