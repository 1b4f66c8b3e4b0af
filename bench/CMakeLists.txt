# Micro-benchmarks (Google Benchmark). Whole-stage run-time-against-error benchmarks arrive with
# `srf bench` (docs/ARCHITECTURE.md). Run: out/bench/srf_micro_bench --benchmark_out=FILE.json
add_executable(srf_micro_bench core_bench.cc)
target_link_libraries(srf_micro_bench PRIVATE srf_core opencv_calib3d benchmark::benchmark benchmark::benchmark_main)

# The simulator's whole-rig benchmark: out/bench/srf_sim_bench [--doll] --out sim-bench.json
add_executable(srf_sim_bench sim_bench.cc)
target_link_libraries(srf_sim_bench PRIVATE srf_sim)
target_compile_definitions(srf_sim_bench PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
