# srf_sim_devices: the simulated Tic (device side of the USB transport), the simulated GPIO
# chip, a scaled clock, and their registration as the "sim" back end. Uses hw/ and
# sim/world_state.h only.
add_library(srf_sim_devices register.cc scaled_clock.cc sim_gpio.cc sim_tic.cc)
target_link_libraries(srf_sim_devices PUBLIC srf_hw srf_core)
