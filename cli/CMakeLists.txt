add_executable(srf main.cc slurm_command.cc rig_command.cc scan_command.cc image_command.cc calibrate_command.cc
               hw_command.cc bench_command.cc sim_command.cc report_command.cc render_command.cc
               build_command.cc verify_command.cc acquire_command.cc run_command.cc view_command.cc usage.cc)
add_dependencies(srf srf_version_header)
target_link_libraries(srf PRIVATE srf_core srf_acquire srf_calibrate srf_hw srf_sim srf_sim_devices
                      srf_bench srf_render srf_build srf_pipeline srf_score srf_view)
