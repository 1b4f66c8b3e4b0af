# srf_hw: device interfaces and the real back ends (Aravis, Tic over libusb, libgpiod).
add_library(srf_hw clock.cc)
target_link_libraries(srf_hw PUBLIC srf_core)
