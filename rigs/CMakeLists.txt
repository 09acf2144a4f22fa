# rigs: device interfaces, their simulated twins, real drivers and the
# protocol runner.
set(_rigs_modules "")
foreach(sub camera motion gpiod tracking ultrasound marker display protocol)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
    list(APPEND _rigs_modules rigs_${sub})
  endif()
endforeach()

add_library(rigs INTERFACE)
add_library(calbench::rigs ALIAS rigs)
target_link_libraries(rigs INTERFACE calbench::cal ${_rigs_modules})
