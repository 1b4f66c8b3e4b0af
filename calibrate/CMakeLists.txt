# srf_calibrate: its sources land with the issue that builds this stage (docs/ARCHITECTURE.md lists
# what each folder holds). Until then the target exists so the layering is in place.
add_library(srf_calibrate INTERFACE)
target_link_libraries(srf_calibrate INTERFACE srf_core)
