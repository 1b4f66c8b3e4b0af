# srf_score: renders of a simulated rig's scan against the truth (`srf sim score`, the bench).
add_library(srf_score score.cc)
target_link_libraries(srf_score PUBLIC srf_sim srf_render)
# srf_pipeline: the chain of stages on one scan (`srf run`), above the stages and the report page.
add_library(srf_pipeline pipeline.cc devices.cc)
target_link_libraries(srf_pipeline PUBLIC srf_core srf_scan srf_acquire srf_calibrate srf_build srf_render
                      srf_sim srf_score PRIVATE srf_hw srf_sim_devices srf_bench opencv_imgcodecs)
