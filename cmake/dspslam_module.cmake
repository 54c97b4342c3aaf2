# dspslam_module(NAME DEPS <modules...> LIBS <external targets...>)
#
# One library target `dspslam_<NAME>` from every `*.cc` in the current folder except `*_test.cc`,
# and one GoogleTest executable `dspslam_<NAME>_test` from the `*_test.cc` files, registered
# with CTest. DEPS names other modules (without the prefix); DESIGN §3 says which are allowed.
function(dspslam_module name)
  cmake_parse_arguments(M "" "" "DEPS;LIBS;TEST_LIBS" ${ARGN})
  file(GLOB all_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
  file(GLOB test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
  set(lib_sources ${all_sources})
  if(test_sources)
    list(REMOVE_ITEM lib_sources ${test_sources})
  endif()
  set(target dspslam_${name})
  set(dep_targets)
  foreach(dep IN LISTS M_DEPS)
    list(APPEND dep_targets dspslam_${dep})
  endforeach()
  if(lib_sources)
    add_library(${target} ${lib_sources})
    set(scope PUBLIC)
  else()  # header-only module
    add_library(${target} INTERFACE)
    set(scope INTERFACE)
  endif()
  target_include_directories(${target} ${scope} ${PROJECT_SOURCE_DIR}/src)
  target_link_libraries(${target} ${scope} ${dep_targets} ${M_LIBS})

  if(DSPSLAM_BUILD_TESTS AND test_sources)
    add_executable(${target}_test ${test_sources})
    target_link_libraries(${target}_test PRIVATE ${target} ${M_TEST_LIBS} dspslam_testing GTest::gtest_main GTest::gmock)
    gtest_discover_tests(${target}_test
      WORKING_DIRECTORY ${PROJECT_SOURCE_DIR}
      DISCOVERY_TIMEOUT 60
      PROPERTIES ENVIRONMENT "DSPSLAM_SHARED_DATA=${DSPSLAM_SHARED_DATA_DIR};DSPSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  endif()
endfunction()
