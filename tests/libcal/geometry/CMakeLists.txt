foreach(t rigid_transform plane registration fit homography)
  calbench_test(geometry_${t}_test SOURCES ${t}_test.cc DEPS cal_geometry)
endforeach()
