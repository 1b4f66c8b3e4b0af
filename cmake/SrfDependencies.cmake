# Finds every dependency through its own package config or pkg-config. A missing one stops the
# configure step with the Debian package that provides it; scripts/install-deps installs them all.
find_package(PkgConfig QUIET)
if(NOT PKG_CONFIG_FOUND)
  message(FATAL_ERROR "pkg-config not found: install the Debian package 'pkg-config' (scripts/install-deps).")
endif()

macro(srf_find_package name debian_package)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR "Dependency ${name} not found: install the Debian package '${debian_package}' (scripts/install-deps installs everything).")
  endif()
endmacro()

macro(srf_pkg_check prefix module debian_package)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET ${module})
  if(NOT ${prefix}_FOUND)
    message(FATAL_ERROR "Dependency ${module} (pkg-config) not found: install the Debian package '${debian_package}' (scripts/install-deps installs everything).")
  endif()
endmacro()

srf_find_package(Eigen3 libeigen3-dev 3.4 NO_MODULE)
srf_find_package(OpenCV libopencv-contrib-dev 4.6 COMPONENTS core imgproc imgcodecs calib3d photo aruco)
srf_find_package(Ceres libceres-dev 2.1)
srf_find_package(OpenEXR libopenexr-dev 3.1)
# binary16 for the reflectance file's PCA data (Imath's half; OpenEXR depends on it).
srf_find_package(Imath libimath-dev 3.1)
# SHA-256 of every stage's inputs and outputs (EVP_sha256).
srf_find_package(OpenSSL libssl-dev 3.0)
# CRC-32 of the reflectance file's chunks (crc32_z).
srf_find_package(ZLIB zlib1g-dev 1.2.9)
srf_find_package(fmt libfmt-dev)
srf_find_package(spdlog libspdlog-dev)
srf_find_package(yaml-cpp libyaml-cpp-dev)
srf_find_package(nlohmann_json nlohmann-json3-dev 3.11)
srf_find_package(CLI11 libcli11-dev)
srf_find_package(TBB libtbb-dev)
srf_find_package(embree libembree-dev 3)
srf_find_package(nanoflann libnanoflann-dev)
srf_find_package(Threads libc6-dev)
# Boost.Beast and Boost.Asio (header-only): srf view's HTTP and WebSocket server (view/server.h).
srf_find_package(Boost libboost-dev 1.74)
srf_pkg_check(ARAVIS aravis-0.8 libaravis-dev)
srf_pkg_check(LIBUSB libusb-1.0 libusb-1.0-0-dev)
srf_pkg_check(GPIODCXX "libgpiodcxx>=1.6" libgpiod-dev)
# The C library too: 1.6's libgpiodcxx.pc does not name it, and its version is a C call.
srf_pkg_check(GPIOD "libgpiod>=1.6" libgpiod-dev)
if(NOT GPIOD_VERSION VERSION_EQUAL GPIODCXX_VERSION)
  message(FATAL_ERROR "libgpiod ${GPIOD_VERSION} (${GPIOD_PREFIX}) and libgpiodcxx ${GPIODCXX_VERSION} (${GPIODCXX_PREFIX}) come from different installations; point PKG_CONFIG_PATH or CMAKE_PREFIX_PATH at one.")
endif()
# libgpiod 2.0 replaced 1.6's C++ API (gpiod::line, gpiod::line_request, chip lookup and
# iterator) by another (gpiod::line_settings, line_config, request_builder, line_request, chips
# by path only); hw/ has one back end for each behind hw/gpio.h, and libgpiodcxx's version picks
# it: Debian 12 has 1.6, Debian 13 2.x.
if(GPIODCXX_VERSION VERSION_GREATER_EQUAL 2)
  set(SRF_GPIOD_API 2)
  set(api_name "2.x")
else()
  set(SRF_GPIOD_API 1)
  set(api_name "1.6")
endif()
message(STATUS "GPIO: libgpiodcxx ${GPIODCXX_VERSION} (pkg-config, ${GPIODCXX_PREFIX}): the "
               "libgpiod ${api_name} back end, hw/gpio_gpiod_v${SRF_GPIOD_API}.cc")
if(SRF_BUILD_TESTS)
  srf_find_package(GTest libgtest-dev)
  # The layering check (scripts/check_layering, tests/layering/).
  srf_find_package(Python3 python3 COMPONENTS Interpreter)
endif()
if(SRF_BUILD_BENCH)
  srf_find_package(benchmark libbenchmark-dev)
endif()

# yaml-cpp 0.7's config names its target yaml-cpp (no namespace); give the code one name.
if(TARGET yaml-cpp AND NOT TARGET yaml-cpp::yaml-cpp)
  add_library(yaml-cpp::yaml-cpp ALIAS yaml-cpp)
endif()
