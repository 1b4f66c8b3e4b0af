# srf_render: the renderer stage (DESIGN.md 5.6). Depends on srf_core, plus the header-only
# nanoflann for the k-d tree of ulr.cc (kept private: no nanoflann type in a header), and on
# srf_build for the one header pair it reads the build stage's output through
# (build/reflectance_file.h, build/pca_block.h; docs/ARCHITECTURE.md section 2).
add_library(srf_render animation.cc frame_renderer.cc impostor.cc lights.cc render_job.cc
  shading.cc splat.cc ulr.cc visibility.cc)
target_link_libraries(srf_render PUBLIC srf_core srf_scan srf_build PRIVATE nanoflann::nanoflann)
