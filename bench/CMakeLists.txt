# Micro-benchmarks (Google Benchmark). Whole-stage run-time-against-error benchmarks arrive with
# `srf bench` (docs/ARCHITECTURE.md). Run: out/bench/srf_micro_bench --benchmark_out=FILE.json
add_executable(srf_micro_bench core_bench.cc)
target_link_libraries(srf_micro_bench PRIVATE srf_core opencv_calib3d benchmark::benchmark benchmark::benchmark_main)

# The renderer's kernels at the doll's scale. Run: out/bench/srf_render_bench
add_executable(srf_render_bench render_bench.cc)
target_link_libraries(srf_render_bench PRIVATE srf_render benchmark::benchmark benchmark::benchmark_main)
target_compile_definitions(srf_render_bench PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

# The build stage: PCA compression (blocks/s) and reflectance decoding (lookups/s).
# Run: out/bench/srf_build_bench --benchmark_out=FILE.json
add_executable(srf_build_bench build_bench.cc)
target_link_libraries(srf_build_bench PRIVATE srf_build benchmark::benchmark benchmark::benchmark_main)
