# apps: thin command-line programs over libcal and rigs. Each program lives
# in its own folder with a CMakeLists.txt that calls calbench_app().
function(calbench_app name)
  cmake_parse_arguments(A "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${A_SOURCES})
  target_link_libraries(${name} PRIVATE ${A_DEPS} CLI11::CLI11)
  target_compile_definitions(${name} PRIVATE
      CALBENCH_VERSION="${PROJECT_VERSION}" CALBENCH_GIT_HASH="${CALBENCH_GIT_HASH}"
      CALBENCH_FIXTURES_DIR="${PROJECT_SOURCE_DIR}/fixtures")
  calbench_warnings(${name})
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

file(GLOB _app_dirs LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir ${_app_dirs})
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()

# The session drives the tools as processes; build them with it. Here,
# after every app folder, since the folders are added in name order and
# calbench-session comes before eval-chain.
foreach(tool cal-intrinsics cal-mirror cal-axis-test cal-wedge cal-marker eval-chain)
  add_dependencies(calbench-session ${tool})
endforeach()

