# Regenerates generated/core/version.h on every build (written only when it changes), so
# `srf --version` names the revision the binary was built from, not the one first configured.
add_custom_target(srf_version_header
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DDST=${CMAKE_BINARY_DIR}/generated/core/version.h
          -DVERSION=${PROJECT_VERSION} -P ${CMAKE_SOURCE_DIR}/cmake/WriteVersion.cmake
  BYPRODUCTS ${CMAKE_BINARY_DIR}/generated/core/version.h
  COMMENT "Stamping the git revision")
