foreach(t scene simulated_camera mirror pose_generator capture_camera needle_scene)
  calbench_test(rigs_camera_${t}_test SOURCES ${t}_test.cc DEPS rigs_camera)
endforeach()
