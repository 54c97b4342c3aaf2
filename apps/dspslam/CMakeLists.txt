# The one CLI, `dspslam`, with a subcommand per job; each subcommand lives in its own cmd_*.cc.
# The run pipeline as a library, so end-to-end tests and benchmarks run what the CLI runs.
add_library(dspslam_runner runner/run_sequence.cc)
target_include_directories(dspslam_runner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dspslam_runner PUBLIC dspslam_system dspslam_io PRIVATE dspslam_sim nlohmann_json::nlohmann_json)

# Sweeps: many cells (input x seed x variant), each a child process, locally or on Slurm.
add_library(dspslam_sweep sweep/process.cc sweep/spec.cc sweep/plan.cc sweep/cell.cc
            sweep/runners.cc sweep/report.cc)
target_include_directories(dspslam_sweep PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dspslam_sweep PUBLIC dspslam_core nlohmann_json::nlohmann_json
                      PRIVATE dspslam_sim dspslam_io yaml-cpp)

file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(dspslam ${cli_sources})
# `dspslam run --objects` falls back to the shipped decoders of this source tree.
target_compile_definitions(dspslam PRIVATE DSPSLAM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_link_libraries(dspslam PRIVATE dspslam_runner dspslam_sweep dspslam_sim dspslam_eval dspslam_io dspslam_camera dspslam_shape dspslam_core CLI11::CLI11)

# The app's tests. Their sources sit in tests/ so that the *.cc glob above does not put them
# into the binary. CLI: the test runs the built `dspslam` (DSPSLAM_CLI_PATH).
function(dspslam_app_test name source)
  cmake_parse_arguments(T "CLI" "" "LIBS" ${ARGN})
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${T_LIBS} dspslam_testing GTest::gtest_main GTest::gmock)
  if(T_CLI)
    target_compile_definitions(${name} PRIVATE DSPSLAM_CLI_PATH="$<TARGET_FILE:dspslam>")
    add_dependencies(${name} dspslam)
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
    DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT
      "DSPSLAM_SHARED_DATA=${DSPSLAM_SHARED_DATA_DIR};DSPSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endfunction()

if(DSPSLAM_BUILD_TESTS)
  # `dspslam eval traj` end to end on tests/data.
  dspslam_app_test(dspslam_cli_eval_test tests/eval_cli_test.cc CLI LIBS dspslam_eval)
  # `dspslam run` as a user meets it: exit codes, whole results, signals.
  dspslam_app_test(dspslam_cli_run_test tests/run_cli_test.cc CLI)
  # End-to-end SLAM runs (simulated tiny preset; KITTI raw frames when ../shared/data exists).
  dspslam_app_test(dspslam_run_test tests/run_test.cc
                   LIBS dspslam_runner dspslam_sim dspslam_eval)
  # The sweep's parts (spec, plan, report, resumption, processes) without the SLAM binary.
  dspslam_app_test(dspslam_sweep_test tests/sweep_test.cc LIBS dspslam_sweep)
  # Sweeps with the built binary: resumption after a kill, and Slurm against --jobs 2.
  dspslam_app_test(dspslam_sweep_cli_test tests/sweep_cli_test.cc CLI LIBS dspslam_sweep)
  # The classical LiDAR detector measured on simulated sequences (detect may not use sim).
  dspslam_app_test(dspslam_detect_eval_test tests/detect_eval_test.cc
                   LIBS dspslam_detect dspslam_sim dspslam_io nlohmann_json::nlohmann_json)
endif()
