# One GoogleTest target per module; CTest runs them all. Labels: `unit` for fast tests,
# `e2e` for the slow end-to-end runs on the simulated rig (ctest -L e2e / -LE e2e).
# RESOURCE_LOCK names a resource the target's tests must not share with each other under
# `ctest -j` (e.g. the GigE Vision port on 127.0.0.1 that every fake camera binds).
function(srf_add_test name)
  cmake_parse_arguments(T "" "LABEL;RESOURCE_LOCK" "SOURCES;LIBS" ${ARGN})
  if(NOT T_LABEL)
    set(T_LABEL unit)
  endif()
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main GTest::gmock)
  target_compile_definitions(${name} PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
                                             SRF_BINARY_DIR="${CMAKE_BINARY_DIR}")
  set(lock)
  if(T_RESOURCE_LOCK)
    set(lock RESOURCE_LOCK ${T_RESOURCE_LOCK})
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${T_LABEL} ${lock} DISCOVERY_TIMEOUT 60)
endfunction()

srf_add_test(srf_core_tests
  SOURCES core/camera_test.cc core/fs_test.cc core/geometry_test.cc core/image_test.cc
          core/options_test.cc core/parallel_test.cc core/ply_test.cc core/progress_test.cc core/rig_test.cc
          core/warp_test.cc core/calibrated_rig_test.cc core/nearest_test.cc
          core/yaml_map_test.cc
  LIBS srf_core opencv_calib3d)

# The scan folder: its layout, manifest, stage records and lock, the surfel PLY and the reflectance
# file (whose test views the build stage's compressor makes).
srf_add_test(srf_scan_tests
  SOURCES scan/digest_cache_test.cc scan/json_file_test.cc scan/layout_test.cc
          scan/reflectance_file_test.cc scan/scan_folder_test.cc
          scan/surfels_ply_test.cc
  LIBS srf_scan srf_build)

srf_add_test(srf_render_tests
  SOURCES render/impostor_test.cc render/shading_test.cc render/splat_test.cc render/ulr_test.cc
  LIBS srf_render)

srf_add_test(srf_cli_tests SOURCES cli/cli_test.cc cli/conventions_test.cc LIBS srf_core srf_scan)
add_dependencies(srf_cli_tests srf)
# Records, messages and output formats of srf on small scans made in the test (seconds).
srf_add_test(srf_cli_records_tests SOURCES cli/records_test.cc cli/output_formats_test.cc
  LIBS srf_core srf_scan srf_acquire srf_render srf_sim srf_build)
add_dependencies(srf_cli_records_tests srf)
# The chain (pipeline/pipeline.h) end to end on a three-camera copy of the small rig, its capture
# first killed inside `srf run`, and `srf run`'s table (about a minute and a half).
srf_add_test(srf_pipeline_tests SOURCES pipeline/pipeline_test.cc LIBS srf_pipeline LABEL e2e)
add_dependencies(srf_pipeline_tests srf)

srf_add_test(srf_acquire_tests SOURCES acquire/bracket_test.cc acquire/hdr_test.cc acquire/journal_test.cc acquire/plan_test.cc LIBS srf_acquire opencv_photo)

srf_add_test(srf_calibrate_tests SOURCES calibrate/colmap_test.cc calibrate/intrinsics_test.cc calibrate/rig_ba_test.cc calibrate/lamps_test.cc LIBS srf_calibrate opencv_imgcodecs)

# The calibration stage on simulated target and sphere captures (sim renders, calibrate solves).
srf_add_test(srf_calibrate_scan_tests SOURCES calibrate/scan_calibration_test.cc
  LIBS srf_calibrate srf_sim LABEL e2e)
# srf calibrate --method colmap: the colmap program on a simulated textured scan (1.5 min).
srf_add_test(srf_calibrate_colmap_tests SOURCES calibrate/colmap_sfm_test.cc
  LIBS srf_calibrate srf_sim LABEL e2e)

srf_add_test(srf_hw_tests
  SOURCES hw/aravis_camera_test.cc hw/devices_test.cc hw/gpio_test.cc hw/tic_test.cc
          hw/usb_test.cc
  LIBS srf_hw srf_sim_devices PkgConfig::ARAVIS
  RESOURCE_LOCK gvcp_loopback)
# Which libgpiod back end srf_hw was built with (cmake/SrfDependencies.cmake); only this file.
set_source_files_properties(hw/gpio_test.cc PROPERTIES
  COMPILE_DEFINITIONS SRF_GPIOD_API=${SRF_GPIOD_API})

# `srf hw check` against Aravis's own fake camera program (arv-fake-gv-camera-0.8, a separate
# process) in the test's own network namespace (acquire/private_loopback.h): no port shared with
# the in-process fakes, no RESOURCE_LOCK. Needs root.
srf_add_test(srf_hw_fake_program_tests
  SOURCES hw/aravis_fake_program_test.cc
  LIBS srf_hw PkgConfig::ARAVIS
  LABEL e2e)
add_dependencies(srf_hw_fake_program_tests srf)

srf_add_test(srf_build_tests
  SOURCES build/pca_test.cc
  LIBS srf_build)

# The build stage on simulated scans (silhouettes, hull, surfels, visibility, srf build/verify).
srf_add_test(srf_build_stage_tests
  SOURCES build/hull_test.cc build/stage_test.cc build/shard_test.cc
  LIBS srf_build srf_sim opencv_imgproc)

# The GigE Vision fake binds the GVCP port on 127.0.0.1, as the hw tests' fakes do.
srf_add_test(srf_sim_tests
  SOURCES sim/material_test.cc sim/mesh_io_test.cc sim/scene_test.cc sim/tracer_test.cc
          sim/glass_test.cc
          sim/sensor_test.cc sim/sim_camera_test.cc sim/gv_fake_camera_test.cc
          sim/truth_scan_test.cc sim/calib_objects_test.cc sim/truth_compare_test.cc
  LIBS srf_sim
  RESOURCE_LOCK gvcp_loopback)

# Writes the binary seeds of the fuzz corpus (tests/fuzz/README.md); not a test.
add_executable(srf_fuzz_seeds fuzz/make_seeds.cc)
target_link_libraries(srf_fuzz_seeds PRIVATE srf_acquire srf_build srf_calibrate srf_core)
target_compile_definitions(srf_fuzz_seeds PRIVATE SRF_SOURCE_DIR="${CMAKE_SOURCE_DIR}")

srf_add_test(srf_bench_tests SOURCES bench/report_test.cc bench/pareto_test.cc
  LIBS srf_bench srf_sim)

# The numerical stress suite: bounds at the edges, run in CI.
srf_add_test(srf_stress_tests SOURCES stress/stress_test.cc
  LIBS srf_acquire srf_build srf_render srf_core)

# The renderer's frames on a tiny simulated scan (tests/render/sim_scan_fixture.h), lights and
# animation files.
srf_add_test(srf_render_frame_tests
  SOURCES render/frame_renderer_test.cc render/lights_test.cc
  LIBS srf_render srf_sim srf_build)

# `srf sim score` (pipeline/score.h) on a tiny simulated scan.
srf_add_test(srf_score_tests SOURCES render/score_test.cc LIBS srf_score srf_build)

# The capture on the simulated rig: in process (faults, disk, accuracy) and the real `srf` as a
# child process (SIGKILL and SIGINT, then --resume).
srf_add_test(srf_acquire_capture_tests
  SOURCES acquire/capture_test.cc acquire/resume_e2e_test.cc
  LIBS srf_acquire srf_sim srf_sim_devices opencv_photo
  LABEL e2e)
add_dependencies(srf_acquire_capture_tests srf)

# One capture of the small rig through the real GigE Vision path: six in-process Aravis fakes,
# one per address of the test's own network namespace (acquire/private_loopback.h), so it shares
# no port with the other fake-camera tests and takes no RESOURCE_LOCK. Needs root; 1.5 to 2
# minutes on two shared cores.
srf_add_test(srf_acquire_gige_tests
  SOURCES acquire/gige_capture_test.cc
  LIBS srf_acquire srf_sim srf_sim_devices PkgConfig::ARAVIS
  LABEL e2e)

# srf view (view/): the request parser, the server against a test frame source (the
# hostile-input checks among them) and the frame source on the renderer, on a tiny simulated scan.
srf_add_test(srf_view_tests
  SOURCES view/view_state_test.cc view/server_test.cc view/view_scene_test.cc
  LIBS srf_view srf_render srf_sim srf_build opencv_imgcodecs)

# srf view in a real browser: Debian's headless Chromium driven through the DevTools protocol
# (tests/view/cdp.py, a client on the standard library): the page loads, its first frame is
# `srf render --frame 0`'s still byte for byte, a light handle's drag relights, the timeline's
# scrub deforms, requests and sockets without the token are refused. `--bench FILE` measures the
# latencies (docs/GUIDE.md, section 8).
add_test(NAME view.browser
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/view/view_browser_test.py
          --srf $<TARGET_FILE:srf> --root ${CMAKE_SOURCE_DIR})
set_tests_properties(view.browser PROPERTIES LABELS e2e TIMEOUT 300)

# Sharded rendering and its encode step (render/render_job.h) on a tiny simulated scan.
srf_add_test(srf_render_shard_tests SOURCES render/render_shard_test.cc LIBS srf_render srf_sim
  srf_build)

# The render stage's record in scan.json (render/render_stage.h) on a tiny simulated scan.
srf_add_test(srf_render_stage_tests SOURCES render/render_stage_test.cc LIBS srf_render srf_sim srf_build)

# The sbatch scripts of core/slurm.h and `srf slurm --dry-run` (no cluster).
srf_add_test(srf_slurm_script_tests SOURCES slurm/slurm_script_test.cc LIBS srf_core srf_scan)
add_dependencies(srf_slurm_script_tests srf)

# The sharded build and render through a one-node Slurm cluster the test starts and stops
# (munged, slurmctld, slurmd on loopback); slow. Needs slurm-wlm and munge (scripts/install-deps).
srf_add_test(srf_slurm_tests SOURCES slurm/slurm_cluster_test.cc LIBS srf_core srf_sim LABEL e2e
  RESOURCE_LOCK slurm_cluster)
add_dependencies(srf_slurm_tests srf)

# The layering of docs/ARCHITECTURE.md section 2: no stage includes another stage's header
# (allowed edges in tests/layering/allowed_includes.txt), on the real tree, and the checker itself
# failing on its fixture's planted include.
add_test(NAME layering.tree
  COMMAND Python3::Interpreter ${CMAKE_SOURCE_DIR}/scripts/check_layering --root ${CMAKE_SOURCE_DIR})
add_test(NAME layering.fixture
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/layering/layering_test.py)
set_tests_properties(layering.tree layering.fixture PROPERTIES LABELS unit)

# The command lines of README.md and docs/*.md, run on the simulated rig or parsed
# (tests/docs/docs_commands.py); the list of lines it ran is out/docs-commands.txt, which .ci/run
# prints.
add_test(NAME docs.commands
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/docs/docs_commands.py
          --srf $<TARGET_FILE:srf> --root ${CMAKE_SOURCE_DIR}
          --log ${CMAKE_BINARY_DIR}/docs-commands.txt)
add_test(NAME docs.extractor
  COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/docs/docs_commands_test.py
          $<TARGET_FILE:srf>)
set_tests_properties(docs.commands docs.extractor PROPERTIES LABELS unit)
