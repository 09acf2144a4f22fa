foreach(t feature_extraction smooth_differentiator)
  calbench_test(libcal_needle_${t}_test SOURCES ${t}_test.cc DEPS cal_needle rigs_camera)
endforeach()
