# srf_sim: the synthetic world, the ground-truth tracer, the sensor model and the simulated
# devices behind the hw/ interfaces (docs/ARCHITECTURE.md).
add_library(srf_sim INTERFACE)
target_link_libraries(srf_sim INTERFACE srf_core srf_hw)
add_subdirectory(devices)
