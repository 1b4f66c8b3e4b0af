# srf_bench: the `srf bench` harness and its suites (whole stages, run time against error).
add_library(srf_bench harness.cc suites.cc report.cc pareto.cc render_suite.cc acquire_suite.cc)
add_dependencies(srf_bench srf_version_header)
target_link_libraries(srf_bench PUBLIC srf_core srf_acquire srf_calibrate srf_build srf_render
                      opencv_imgcodecs)
# The acquire, calibrate, render and build suites capture or make their scans and masks with the simulator
# (its devices, tests/render/sim_scan_fixture.h, the source tree's rig files).
target_link_libraries(srf_bench PUBLIC srf_sim srf_sim_devices srf_score opencv_imgproc opencv_photo)
target_compile_definitions(srf_bench PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

if(NOT SRF_BUILD_BENCH)
  return()
endif()

# Micro-benchmarks (Google Benchmark). Whole-stage run time against error is
# `srf bench` (the srf_bench library above). Run: out/bench/srf_micro_bench --benchmark_out=FILE.json
# parallel_bench.cc: core/parallel.h's loops against the loop they replaced, side by side.
add_executable(srf_micro_bench core_bench.cc parallel_bench.cc)
target_link_libraries(srf_micro_bench PRIVATE srf_core opencv_calib3d benchmark::benchmark benchmark::benchmark_main)

# SHA-256 of a 1 GB file: the old scalar implementation against OpenSSL, side by side.
# Run: out/bench/srf_sha256_bench --out sha256-bench.json
add_executable(srf_sha256_bench sha256_bench.cc)
target_link_libraries(srf_sha256_bench PRIVATE srf_core srf_scan)

# The capture's kernels: MergeHdr against OpenCV's MergeDebevec, the adaptive bracket's pass.
# Run: out/bench/srf_acquire_bench
add_executable(srf_acquire_bench acquire_bench.cc)
target_link_libraries(srf_acquire_bench PRIVATE srf_acquire opencv_photo benchmark::benchmark benchmark::benchmark_main)

# OpenEXR's lossless compressions on captured images: size against encoding time, 1 and 2 threads.
# Run: out/bench/srf_exr_bench --out exr-bench.json
add_executable(srf_exr_bench exr_bench.cc)
target_link_libraries(srf_exr_bench PRIVATE srf_sim srf_core)
target_compile_definitions(srf_exr_bench PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The renderer's kernels at the doll's scale. Run: out/bench/srf_render_bench
add_executable(srf_render_bench render_bench.cc)
target_link_libraries(srf_render_bench PRIVATE srf_render benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(srf_render_bench PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The build stage: PCA compression (blocks/s) and reflectance decoding (lookups/s).
# Run: out/bench/srf_build_bench --benchmark_out=FILE.json
add_executable(srf_build_bench build_bench.cc)
target_link_libraries(srf_build_bench PRIVATE srf_build benchmark::benchmark benchmark::benchmark_main)

# The simulator's whole-rig benchmark: out/bench/srf_sim_bench [--doll] --out sim-bench.json
add_executable(srf_sim_bench sim_bench.cc)
target_link_libraries(srf_sim_bench PRIVATE srf_sim)
target_compile_definitions(srf_sim_bench PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
