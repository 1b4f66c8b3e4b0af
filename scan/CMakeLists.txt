# srf_scan: the scan folder as a library: its layout (layout.h), its manifest and stage records
# (scan_folder.h). Depends on core only; every stage reads and writes a scan through it.
add_library(srf_scan layout.cc scan_folder.cc)
add_dependencies(srf_scan srf_version_header)
target_link_libraries(srf_scan PUBLIC srf_core)
