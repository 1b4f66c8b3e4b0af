# Captured view 0 under its table step's capture lamp 0 (the default light), not deformed: what
# the scan itself holds, so `srf sim score SCAN --anim configs/anims/captured_view.yaml` measures
# how much of a capture the chain keeps (splatting, surfel density, compression, HDR).
frames: 1
camera: {view: 0}
