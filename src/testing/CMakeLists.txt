# Helpers for the tests only (temporary folders, the shared real-data folder).
add_library(dspslam_testing STATIC test_support.cc)
target_include_directories(dspslam_testing PUBLIC ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(dspslam_testing PUBLIC GTest::gtest)
