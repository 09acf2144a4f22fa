# tests/ mirrors the source folders: libcal/x/y.cc is tested by
# tests/libcal/x/y_test.cc. calbench_test() makes one gtest binary per test file.
function(calbench_test name)
  cmake_parse_arguments(T "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_DEPS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
      CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
      CALBENCH_FIXTURES_DIR="${PROJECT_SOURCE_DIR}/fixtures"
      CALBENCH_REAL_DATA_DIR="${PROJECT_SOURCE_DIR}/../shared/data/real"
      CALBENCH_BINARY_DIR="${PROJECT_BINARY_DIR}")
  calbench_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

# Only leaf folders (tests/libcal/geometry, tests/rigs/motion, ...) have a
# CMakeLists.txt; each is picked up here.
file(GLOB_RECURSE _test_lists ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
foreach(list ${_test_lists})
  get_filename_component(dir ${list} DIRECTORY)
  if(NOT dir MATCHES "/benchmarks$")
    add_subdirectory(${dir})
  endif()
endforeach()
