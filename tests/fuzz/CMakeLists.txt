# libFuzzer targets for every parser of outside input (tests/fuzz/README.md). Configured only
# with -DSRF_FUZZ=ON and clang; scripts/fuzz builds and runs them.
set(SRF_FUZZ_TARGETS)
function(srf_add_fuzzer name)
  cmake_parse_arguments(F "" "" "LIBS" ${ARGN})
  add_executable(${name}_fuzz ${name}_fuzz.cc)
  target_link_libraries(${name}_fuzz PRIVATE ${F_LIBS})
  target_link_options(${name}_fuzz PRIVATE -fsanitize=fuzzer)
  set(SRF_FUZZ_TARGETS ${SRF_FUZZ_TARGETS} ${name}_fuzz PARENT_SCOPE)
endfunction()

srf_add_fuzzer(rig_yaml LIBS srf_sim)
srf_add_fuzzer(scene_yaml LIBS srf_sim)
srf_add_fuzzer(warp_yaml LIBS srf_core)
srf_add_fuzzer(mesh LIBS srf_sim)
srf_add_fuzzer(surfels_ply LIBS srf_scan)
srf_add_fuzzer(reflectance LIBS srf_scan)
srf_add_fuzzer(image LIBS srf_core)
srf_add_fuzzer(colmap LIBS srf_calibrate)
srf_add_fuzzer(json LIBS srf_acquire)
srf_add_fuzzer(view_request LIBS srf_view_server)
srf_add_fuzzer(scan_records LIBS srf_scan)
# Not a fuzzer: srf view's server tests (tests/view/server_test.cc, the hostile-input checks among
# them) under the same sanitizers; scripts/fuzz runs it after the fuzzers.
find_package(GTest REQUIRED)
add_executable(view_server_sanitized ../view/server_test.cc)
target_link_libraries(view_server_sanitized PRIVATE srf_view_server GTest::gtest GTest::gtest_main)
add_custom_target(fuzzers DEPENDS ${SRF_FUZZ_TARGETS} view_server_sanitized)
