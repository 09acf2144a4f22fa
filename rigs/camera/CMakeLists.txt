calbench_module(rigs_camera
  SOURCES scene.cc simulated_camera.cc pose_generator.cc
  DEPS cal_camera cal_geometry PkgConfig::APRILTAG)
