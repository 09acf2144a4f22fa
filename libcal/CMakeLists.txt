# libcal: pure computation and file formats. No hardware, no global state,
# no printing. One static library per folder; calbench::cal bundles them.

calbench_module(cal_geometry
  SOURCES geometry/rigid_transform.cc geometry/transform_covariance.cc geometry/plane.cc geometry/registration.cc
          geometry/fit.cc geometry/homography.cc
  DEPS Eigen3::Eigen)

# Each further folder adds itself here, e.g.
#   calbench_module(cal_io SOURCES io/... DEPS cal_geometry nlohmann_json::nlohmann_json)
# Order matters only for readability: CMake resolves target links lazily.
set(_cal_modules "")
foreach(sub io camera intrinsics mirror ultrasound marker accuracy needle chain)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${sub}/CMakeLists.txt)
    add_subdirectory(${sub})
    list(APPEND _cal_modules cal_${sub})
  endif()
endforeach()

# Report figures need VTK; they stay out of calbench::cal so that a tracker
# linking the calibration code does not pull in a renderer.
add_subdirectory(report)

add_library(cal INTERFACE)
add_library(calbench::cal ALIAS cal)
target_link_libraries(cal INTERFACE cal_geometry ${_cal_modules})

# calbench::tracker, the part of libcal a tracker links: calibration
# documents (read, validate, write), frames, lens models and projection,
# rigid transforms with covariance and their propagation. One shared library
# made of cal_geometry's and cal_io's object files (position-independent,
# compiled once for both) and the lens model, so that the private dependencies (OpenSSL, mrcal, valijson)
# stay out of the consumer's compile and link lines; only Eigen and
# nlohmann_json appear in the installed headers. cmake/calbench_package.cmake
# installs it.
add_library(calbench_tracker SHARED camera/lens_model.cc
    $<TARGET_OBJECTS:cal_geometry> $<TARGET_OBJECTS:cal_io>)
add_library(calbench::tracker ALIAS calbench_tracker)
# cal_io here only for its usage requirements (OpenSSL, ...): its objects
# are already in, so the linker takes nothing from the archive.
target_link_libraries(calbench_tracker
  PUBLIC Eigen3::Eigen nlohmann_json::nlohmann_json
  PRIVATE cal_io mrcal::mrcal)
target_include_directories(calbench_tracker PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/calbench>)
target_compile_features(calbench_tracker PUBLIC cxx_std_20)
# 0.x: every minor release may break the ABI.
set_target_properties(calbench_tracker PROPERTIES EXPORT_NAME tracker
    VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}.${PROJECT_VERSION_MINOR})
calbench_warnings(calbench_tracker)
