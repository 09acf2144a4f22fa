# Fuzz targets: one libFuzzer-style entry point (LLVMFuzzerTestOneInput) per
# parser of a file input, linked with the stand-alone fuzz_driver.cc (GCC has
# no libFuzzer). Each is a ctest test that runs its seed corpus
# (corpus/<target>/) and then a fixed, seeded number of mutations (RUNS, about
# 5 s of a Release build each) within a time cap, so CI tries the same inputs
# every run and the whole set adds well under a minute; see fuzz_driver.cc.
set(CALBENCH_FUZZ_SECONDS 10 CACHE STRING "Time cap per fuzz target in ctest, seconds")

add_library(calbench_fuzz_driver STATIC fuzz_driver.cc)
calbench_warnings(calbench_fuzz_driver)
# Under the sanitizers the driver lets them report crashes and saves the
# input from their death callback.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
  target_compile_definitions(calbench_fuzz_driver PRIVATE CALBENCH_FUZZ_SANITIZED=1)
endif()

function(calbench_fuzz_target name)
  cmake_parse_arguments(F "" "RUNS" "DEPS" ${ARGN})
  add_executable(fuzz_${name} fuzz_${name}.cc)
  target_include_directories(fuzz_${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(fuzz_${name} PRIVATE ${F_DEPS} calbench_fuzz_driver)
  calbench_warnings(fuzz_${name})
  add_test(NAME fuzz_${name}
           COMMAND fuzz_${name} --seed 1 --runs ${F_RUNS} --max-seconds ${CALBENCH_FUZZ_SECONDS}
                   --crash-dir ${CMAKE_CURRENT_BINARY_DIR}/crashes
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  set_tests_properties(fuzz_${name} PROPERTIES TIMEOUT 120 LABELS fuzz)
endfunction()

calbench_fuzz_target(document RUNS 8000 DEPS cal_io)
calbench_fuzz_target(target_fixture RUNS 20000 DEPS cal_io)
calbench_fuzz_target(mirror_fixture RUNS 20000 DEPS cal_io)
calbench_fuzz_target(lens_model_name RUNS 20000 DEPS cal_io)
calbench_fuzz_target(camera_model RUNS 3000 DEPS cal_io)
calbench_fuzz_target(transducer_fixture RUNS 6000 DEPS cal_mirror_app_support)
calbench_fuzz_target(bench RUNS 8000 DEPS rigs_protocol)
calbench_fuzz_target(run_log RUNS 6000 DEPS rigs_protocol)
calbench_fuzz_target(corners_vnl RUNS 8000 DEPS cal_intrinsics)
calbench_fuzz_target(phantom_fixture RUNS 8000 DEPS cal_ultrasound)
calbench_fuzz_target(measurement_file RUNS 6000 DEPS cal_accuracy)
calbench_fuzz_target(metaimage RUNS 8000 DEPS cal_io)
