# srf_render: the renderer stage (DESIGN.md 5.6). Depends on srf_core only, plus the header-only
# nanoflann for the k-d tree of ulr.cc (kept private: no nanoflann type in a header).
add_library(srf_render impostor.cc splat.cc ulr.cc)
target_link_libraries(srf_render PUBLIC srf_core PRIVATE nanoflann::nanoflann)
