# srf_acquire: capture planning and execution, exposure brackets, HDR response and merge.
add_library(srf_acquire bracket.cc capture.cc hdr.cc journal.cc plan.cc)
target_link_libraries(srf_acquire PUBLIC srf_core srf_hw srf_scan)
