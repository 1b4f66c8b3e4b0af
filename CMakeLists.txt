cmake_minimum_required(VERSION 3.25)
project(srfkit VERSION 0.1.0 LANGUAGES C CXX)

# The binary directory is out/, never build/: build/ is a pipeline stage.
if(CMAKE_BINARY_DIR STREQUAL CMAKE_SOURCE_DIR OR CMAKE_BINARY_DIR STREQUAL "${CMAKE_SOURCE_DIR}/build")
  message(FATAL_ERROR "Configure into out/ (cmake -S . -B out -G Ninja): build/ is the build stage's source folder.")
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(SRF_ASAN "Build with AddressSanitizer" OFF)
option(SRF_UBSAN "Build with UndefinedBehaviorSanitizer" OFF)
option(SRF_BUILD_TESTS "Build the GoogleTest suites" ON)
option(SRF_BUILD_BENCH "Build the benchmarks" ON)
option(SRF_FUZZ "Build the libFuzzer targets (clang; scripts/fuzz)" OFF)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

add_compile_options(-Wall -Wextra)
if(SRF_ASAN)
  add_compile_options(-fsanitize=address -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address)
endif()
if(SRF_UBSAN)
  add_compile_options(-fsanitize=undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=undefined)
endif()

if(SRF_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SRF_FUZZ needs clang (scripts/fuzz configures it: CXX=clang++).")
  endif()
  # Coverage for libFuzzer in every library; AddressSanitizer and UndefinedBehaviorSanitizer
  # turn a read out of bounds or undefined behaviour into a finding.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

list(APPEND CMAKE_MODULE_PATH "${CMAKE_SOURCE_DIR}/cmake")
include(SrfDependencies)
include(SrfVersion)

# Every header is included as "core/...", "hw/...": the folder is part of the name.
include_directories(${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR}/generated)

if(SRF_BUILD_TESTS)
  enable_testing()
  include(GoogleTest)
endif()

# Layers: core <- scan, hw <- sim, acquire, calibrate, build, render <- bench <- pipeline, view <- cli. Each
# folder is one library target, so a stage that reaches into another stage fails to link.
add_subdirectory(core)
add_subdirectory(scan)
add_subdirectory(hw)
add_subdirectory(sim)
add_subdirectory(acquire)
add_subdirectory(calibrate)
add_subdirectory(build)
add_subdirectory(render)
add_subdirectory(bench)
add_subdirectory(pipeline)
add_subdirectory(view)
add_subdirectory(cli)
if(SRF_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(SRF_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
