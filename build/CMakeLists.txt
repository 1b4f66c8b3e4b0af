# srf_build: the build stage: silhouettes, visual hull, surfels,
# visibility, PCA compression of the reflectance images and the reflectance file (srf/), the
# `srf build` steps and `srf verify`. Depends on core only.
add_library(srf_build pca.cc silhouette.cc hull.cc mesh_ply.cc
                      surfels.cc visibility.cc stage.cc verify.cc shard.cc)
target_link_libraries(srf_build PUBLIC srf_core srf_scan Eigen3::Eigen opencv_core opencv_imgproc Imath::Imath
                      ZLIB::ZLIB)
