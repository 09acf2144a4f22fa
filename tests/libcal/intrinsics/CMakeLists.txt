foreach(t corners_vnl real_data simulated)
  calbench_test(intrinsics_${t}_test SOURCES ${t}_test.cc DEPS cal_intrinsics)
endforeach()
target_link_libraries(intrinsics_simulated_test PRIVATE rigs_camera)
