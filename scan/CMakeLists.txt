# srf_scan: the scan folder as a library: its layout (layout.h), its manifest and stage records
# (scan_folder.h) with its cache of file digests (digest_cache.h), the readers and writers of the files stages hand over (surfels_ply.h,
# reflectance_file.h with the block decoder pca_block.h). Depends on core only; every stage reads
# and writes a scan through it. Imath (half) and zlib (CRC-32) appear in its headers.
add_library(srf_scan digest_cache.cc json_file.cc layout.cc reflectance_file.cc scan_folder.cc
                     surfels_ply.cc)
add_dependencies(srf_scan srf_version_header)
target_link_libraries(srf_scan PUBLIC srf_core Imath::Imath ZLIB::ZLIB)
