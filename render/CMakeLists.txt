# srf_render: the renderer stage (DESIGN.md 5.6). Depends on srf_core only.
add_library(srf_render impostor.cc splat.cc)
target_link_libraries(srf_render PUBLIC srf_core)
