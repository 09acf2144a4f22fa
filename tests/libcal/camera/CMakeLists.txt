foreach(t lens_model detection image_header)
  calbench_test(camera_${t}_test SOURCES ${t}_test.cc DEPS cal_camera)
endforeach()
# Scored against the ray-traced twin's true corners.
foreach(t saddle_refinement detection_hard_views)
  calbench_test(camera_${t}_test SOURCES ${t}_test.cc DEPS cal_camera rigs_camera)
endforeach()
calbench_test(camera_tag_corners_test SOURCES tag_corners_test.cc DEPS cal_camera rigs_camera)
