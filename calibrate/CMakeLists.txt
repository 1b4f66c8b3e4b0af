# srf_calibrate: pattern detection, intrinsics, the turntable rig bundle adjustment, lamps, COLMAP.
add_library(srf_calibrate colmap.cc intrinsics.cc lamps.cc pattern.cc rig_ba.cc scan_calibration.cc)
target_link_libraries(srf_calibrate PUBLIC srf_core opencv_core opencv_imgproc opencv_calib3d
                      opencv_aruco Ceres::ceres)
