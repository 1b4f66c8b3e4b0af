# A structure-from-motion subject: a box wrapped (cylindrical mapping) in OpenCV's graffiti
# photograph and a ball in its baboon, off the table axis, on a wooden slab (Debian opencv-doc
# images, read in place). A doll turning under lamps fixed to the room looks nearly the same at
# every table step (its parts are solids of revolution), and COLMAP's mapper explains it with
# cameras that hardly move; the same texture on a can (whose outline does not change either) left
# the mapper's centres 62 mm RMS from the truth. Boxes change their outline with the table angle
# and this texture is unique around the axis (srf calibrate --method colmap, its test).
# Acq frame, metres, z up. Schema: sim/scene.h.
scene:
  name: graffiti
  backdrop_radiance: 0.01
  backlight_radiance: 2.0
  lamp_intensity: 4.0
parts:
  - name: base
    pose: {translation_m: [0, 0, 0.01]}
    shapes: [{type: box, size_m: [0.2, 0.16, 0.02]}]
    material:
      diffuse: {texture: wood, a: [0.55, 0.35, 0.18], b: [0.33, 0.19, 0.08], scale_m: 0.006}
  - name: can
    pose: {translation_m: [0, 0, 0.12]}
    shapes: [{type: box, size_m: [0.14, 0.1, 0.2]}]
    material:
      diffuse:
        texture: image
        file: /usr/share/doc/opencv-doc/examples/data/graf1.png
        mapping: cylindrical
        scale_m: 0.2
  - name: ball
    pose: {translation_m: [0.04, 0.08, 0.05]}
    shapes: [{type: sphere, radius_m: 0.03}]
    material:
      diffuse:
        texture: image
        file: /usr/share/doc/opencv-doc/examples/data/baboon.jpg
        mapping: spherical
