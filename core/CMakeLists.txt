add_library(srf_core
  camera.cc error.cc fs.cc geometry.cc image.cc log.cc nearest.cc options.h parallel.cc ply.cc
  process.cc progress.cc rig.cc shard.cc slurm.cc shading_frame.cc surfels.cc calibrated_rig.cc
  warp.cc yaml_map.cc image_metrics.cc)
add_dependencies(srf_core srf_version_header)
target_link_libraries(srf_core PUBLIC
  Eigen3::Eigen opencv_core opencv_imgcodecs opencv_imgproc OpenEXR::OpenEXR fmt::fmt spdlog::spdlog
  yaml-cpp::yaml-cpp nlohmann_json::nlohmann_json CLI11::CLI11 Threads::Threads)
# fs.cc's SHA-256; core/fs.h does not expose OpenSSL.
target_link_libraries(srf_core PRIVATE OpenSSL::Crypto)
# parallel.cc's loops; core/parallel.h does not expose TBB.
target_link_libraries(srf_core PRIVATE TBB::tbb)
