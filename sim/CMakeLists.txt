# srf_sim: the synthetic world, the ground-truth tracer, the sensor model and the simulated
# devices behind the hw/ interfaces.
add_library(srf_sim
  material.cc mesh_io.cc scene.cc tracer.cc sensor.cc sim_config.cc sim_world.cc
  virtual_clock.cc sim_camera.cc gv_fake_camera.cc register_cameras.cc warped_truth.cc
  truth_scan.cc calib_objects.cc target_captures.cc truth_compare.cc)
target_link_libraries(srf_sim PUBLIC srf_core srf_hw srf_scan embree opencv_imgproc opencv_imgcodecs
                      PkgConfig::ARAVIS PRIVATE nanoflann::nanoflann)
# Where bare scene names resolve when the rig file sits outside configs/rigs (a scan folder).
target_compile_definitions(srf_sim PRIVATE SRF_CONFIG_DIR="${CMAKE_SOURCE_DIR}/configs")
add_subdirectory(devices)
