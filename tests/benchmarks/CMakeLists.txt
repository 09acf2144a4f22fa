# Benchmarks: a separate target, never part of ctest. Each bench_*.cc file
# here is one Google Benchmark binary; `cmake --build --preset benchmarks`
# builds them all.
add_custom_target(calbench-benchmarks)
file(GLOB _bench_sources ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cc)
foreach(src ${_bench_sources})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} EXCLUDE_FROM_ALL ${src})
  target_link_libraries(${name} PRIVATE calbench::cal calbench::rigs benchmark::benchmark
                        benchmark::benchmark_main)
  target_compile_definitions(${name} PRIVATE CALBENCH_FIXTURES_DIR="${PROJECT_SOURCE_DIR}/fixtures")
  add_dependencies(calbench-benchmarks ${name})
endforeach()
