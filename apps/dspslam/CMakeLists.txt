# The one CLI, `dspslam`, with a subcommand per job; each subcommand lives in its own cmd_*.cc.
file(GLOB cli_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_executable(dspslam ${cli_sources})
target_link_libraries(dspslam PRIVATE dspslam_eval dspslam_io dspslam_camera dspslam_core CLI11::CLI11)
