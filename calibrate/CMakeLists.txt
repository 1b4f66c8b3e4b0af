# srf_calibrate: pattern detection, intrinsics, the turntable rig bundle adjustment, lamps, COLMAP.
# SQLite reads the image ids of COLMAP's database (colmap_sfm.cc).
find_package(SQLite3 REQUIRED)
add_library(srf_calibrate colmap.cc colmap_sfm.cc intrinsics.cc lamps.cc pattern.cc rig_ba.cc
            scan_calibration.cc)
target_link_libraries(srf_calibrate PUBLIC srf_core srf_scan opencv_core opencv_imgproc opencv_calib3d
                      opencv_aruco Ceres::ceres PRIVATE SQLite::SQLite3)
