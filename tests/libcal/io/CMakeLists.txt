# One test binary per libcal/io source file.
foreach(t document_error lens_model schema_validation calibration_document atomic_file
          sha256 provenance utc_time fixtures json_format camera_model_reader)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${t}_test.cc)
    calbench_test(io_${t}_test SOURCES ${t}_test.cc DEPS cal_io)
  endif()
endforeach()
# The lens-model table is checked against mrcal itself.
target_link_libraries(io_lens_model_test PRIVATE cal_camera)
# Acceptance: the camera exports read by OpenCV, a ROS parse (yaml-cpp),
# mrcal and our reader give our projection.
find_package(yaml-cpp REQUIRED)
calbench_test(io_camera_exports_test SOURCES camera_exports_test.cc
              DEPS cal_io cal_intrinsics opencv_core opencv_calib3d yaml-cpp)
# MetaImage volumes, checked against VTK's own reader and writer (what 3-D
# Slicer and ParaView use); VTK and zlib only in the test.
find_package(VTK 9.1 REQUIRED COMPONENTS IOImage CommonCore CommonDataModel)
find_package(ZLIB REQUIRED)
calbench_test(io_metaimage_test SOURCES metaimage_test.cc DEPS cal_io VTK::IOImage VTK::CommonDataModel ZLIB::ZLIB)
