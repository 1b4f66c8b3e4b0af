# srf_render: the renderer stage. Depends on srf_core and srf_scan (the scan's
# surfels, depth maps and reflectance file, scan/reflectance_file.h), plus the header-only
# nanoflann for the k-d tree of ulr.cc (kept private: no nanoflann type in a header).
add_library(srf_render animation.cc frame_renderer.cc impostor.cc lights.cc render_job.cc
  render_stage.cc shading.cc splat.cc ulr.cc visibility.cc)
# opencv_imgproc: the render stage's contact sheet of the frames.
target_link_libraries(srf_render PUBLIC srf_core srf_scan PRIVATE nanoflann::nanoflann
                      opencv_imgproc)
