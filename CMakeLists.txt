cmake_minimum_required(VERSION 3.25)
project(calbench VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(CALBENCH_WERROR "Treat warnings as errors (CI)" OFF)
option(CALBENCH_BUILD_TESTS "Build the test suite" ON)
option(CALBENCH_BUILD_BENCHMARKS "Build the benchmarks (target calbench-benchmarks)" ON)

include(GNUInstallDirs)

# ---- Dependencies: Debian 12 packages only (apps/setup.sh installs them) ----
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4.6 REQUIRED COMPONENTS core imgproc imgcodecs calib3d aruco videoio)
find_package(Ceres 2.1 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(fmt REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)  # header-only: Boost.Math distributions (libcal/chain/statistics.cc)
find_package(PkgConfig REQUIRED)
pkg_check_modules(GPIODCXX REQUIRED IMPORTED_TARGET libgpiodcxx)
pkg_check_modules(APRILTAG REQUIRED IMPORTED_TARGET apriltag)
# mrcal 2.2 ships neither a pkg-config file nor a CMake package.
find_path(MRCAL_INCLUDE_DIR mrcal.h PATH_SUFFIXES mrcal REQUIRED)
find_library(MRCAL_LIBRARY mrcal REQUIRED)
add_library(mrcal::mrcal UNKNOWN IMPORTED)
set_target_properties(mrcal::mrcal PROPERTIES IMPORTED_LOCATION ${MRCAL_LIBRARY}
                      INTERFACE_INCLUDE_DIRECTORIES ${MRCAL_INCLUDE_DIR})

# Git hash for provenance records.
execute_process(COMMAND git rev-parse --short=12 HEAD
                WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE CALBENCH_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE
                ERROR_QUIET)
if(NOT CALBENCH_GIT_HASH)
  set(CALBENCH_GIT_HASH "unknown")
endif()

# calbench_module(NAME SOURCES... DEPS ...): one static library per source
# folder, so a module's tests build without the others.
function(calbench_module name)
  cmake_parse_arguments(M "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${M_SOURCES})
  target_include_directories(${name} PUBLIC
      $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>)
  target_link_libraries(${name} PUBLIC ${M_DEPS})
  calbench_warnings(${name})
endfunction()

function(calbench_warnings target)
  # -Wrestrict: GCC 12 reports false positives inside libstdc++'s
  # std::string at -O3 (GCC bug 105329), so it is off until GCC 13.
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic
      -Wno-missing-field-initializers -Wno-restrict)
  if(CALBENCH_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()

add_subdirectory(libcal)
add_subdirectory(rigs)
add_subdirectory(apps)

install(DIRECTORY fixtures/ DESTINATION ${CMAKE_INSTALL_DATADIR}/calbench/fixtures)
install(FILES libcal/io/calibration-document.schema.json
        DESTINATION ${CMAKE_INSTALL_DATADIR}/calbench COMPONENT tracker)
include(cmake/calbench_package.cmake)

if(CALBENCH_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
if(CALBENCH_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(tests/benchmarks)
endif()
