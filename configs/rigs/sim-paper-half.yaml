# The paper's counts at half the doll-scale resolution: sim-doll.yaml (6 cameras x 72 table steps =
# 432 views, 4 lamps x 15 arm positions = 60 lamp directions) at 680x516, focal lengths and principal
# points scaled by 1/2 (distortion is in normalised coordinates and stays); otherwise sim-paper.yaml
# line for line. Issue 19's once-reported chain (`scripts/bench-scale --rig` this file); `srf acquire
# configs/rigs/sim-paper-half.yaml --dry-run` states its data and device time.
# Schema: docs/FORMATS.md, "rig.yaml". Geometry is nominal; srf calibrate refines it.
rig:
  name: sim-paper-half
  backend: sim
cameras:
  - id: cam0
    width: 680
    height: 516
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 1900, fy: 1900, cx: 339.5, cy: 257.5, k1: -0.05, k2: 0.01}
    cam_from_rig: {eye_m: [0.9962, 0.0000, 0.1872], look_at: [0, 0, 0.1]}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
  - id: cam1
    width: 680
    height: 516
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 1900, fy: 1900, cx: 339.5, cy: 257.5, k1: -0.05, k2: 0.01}
    cam_from_rig: {eye_m: [0.9455, 0.0000, 0.4256], look_at: [0, 0, 0.1]}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
  - id: cam2
    width: 680
    height: 516
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 1900, fy: 1900, cx: 339.5, cy: 257.5, k1: -0.05, k2: 0.01}
    cam_from_rig: {eye_m: [0.8387, 0.0000, 0.6446], look_at: [0, 0, 0.1]}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
  - id: cam3
    width: 680
    height: 516
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 1900, fy: 1900, cx: 339.5, cy: 257.5, k1: -0.05, k2: 0.01}
    cam_from_rig: {eye_m: [0.6820, 0.0000, 0.8314], look_at: [0, 0, 0.1]}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
  - id: cam4
    width: 680
    height: 516
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 1900, fy: 1900, cx: 339.5, cy: 257.5, k1: -0.05, k2: 0.01}
    cam_from_rig: {eye_m: [0.4848, 0.0000, 0.9746], look_at: [0, 0, 0.1]}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
  - id: cam5
    width: 680
    height: 516
    pixel_format: RGB16
    bit_depth: 12
    intrinsics: {fx: 1900, fy: 1900, cx: 339.5, cy: 257.5, k1: -0.05, k2: 0.01}
    cam_from_rig: {eye_m: [0.2588, 0.0000, 1.0659], look_at: [0, 0, 0.1]}
    exposure_min_us: 20
    exposure_max_us: 500000
    readout_s: 0.03
turntable:
  steps: 72
  steps_per_rev: 3200
  microsteps: 16        # the Tic's step mode, 1/16 (200 full steps per revolution)
  set_step_mode: true   # a Tic as shipped is in full step: the driver sets 1/16
  gear_ratio: 18
  speed_deg_s: 20
  accel_deg_s2: 40
lamp_arm:
  positions: 15
  steps_per_rev: 3200
  microsteps: 16        # the Tic's step mode, 1/16 (200 full steps per revolution)
  set_step_mode: true   # a Tic as shipped is in full step: the driver sets 1/16
  gear_ratio: 10
  speed_deg_s: 30
  accel_deg_s2: 60
lamps:
  - id: lamp0
    line: {chip: simchip0, offset: 0}
    elevation_deg: 10
    azimuth_deg: 30
    distance_m: 1.5
  - id: lamp1
    line: {chip: simchip0, offset: 1}
    elevation_deg: 30
    azimuth_deg: 30
    distance_m: 1.5
  - id: lamp2
    line: {chip: simchip0, offset: 2}
    elevation_deg: 50
    azimuth_deg: 30
    distance_m: 1.5
  - id: lamp3
    line: {chip: simchip0, offset: 3}
    elevation_deg: 70
    azimuth_deg: 30
    distance_m: 1.5
backlight: {chip: simchip0, offset: 16}
target: {type: chessboard, cols: 9, rows: 6, square_m: 0.02}
mirror_sphere: {radius_m: 0.025, center_m: [0, 0, 0.025]}
# The simulator's section (sim/sim_config.h lists every key): scene, seed, samples per pixel;
# sensor, calibration errors and faults keep their defaults here.
sim:
  scene: doll
  seed: 1
  samples_per_pixel: 4
