# One GoogleTest target per module; CTest runs them all. Labels: `unit` for fast tests,
# `e2e` for the slow end-to-end runs on the simulated rig (ctest -L e2e / -LE e2e).
function(srf_add_test name)
  cmake_parse_arguments(T "" "LABEL" "SOURCES;LIBS" ${ARGN})
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                             SRF_BINARY_DIR="${CMAKE_BINARY_DIR}")
  gtest_discover_tests(${name} PROPERTIES LABELS ${T_LABEL} DISCOVERY_TIMEOUT 60)
endfunction()

srf_add_test(srf_core_tests
  SOURCES core/camera_test.cc core/fs_test.cc core/geometry_test.cc core/image_test.cc
          core/options_test.cc core/parallel_test.cc core/progress_test.cc core/rig_test.cc
          core/scan_test.cc
  LIBS srf_core opencv_calib3d)

srf_add_test(srf_cli_tests SOURCES cli/cli_test.cc LIBS srf_core)
add_dependencies(srf_cli_tests srf)

srf_add_test(srf_sim_tests
  SOURCES sim/material_test.cc sim/mesh_io_test.cc sim/scene_test.cc sim/tracer_test.cc
          sim/sensor_test.cc sim/sim_camera_test.cc sim/gv_fake_camera_test.cc
  LIBS srf_sim)
