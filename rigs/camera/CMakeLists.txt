calbench_module(rigs_camera
  SOURCES scene.cc simulated_camera.cc pose_generator.cc capture_camera.cc
  DEPS cal_camera cal_geometry PkgConfig::APRILTAG opencv_videoio opencv_imgproc)
