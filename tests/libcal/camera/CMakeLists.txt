foreach(t lens_model detection)
  calbench_test(camera_${t}_test SOURCES ${t}_test.cc DEPS cal_camera)
endforeach()
