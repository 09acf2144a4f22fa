# cal_needle: the needle tracker of Najafi et al. 2015 (closed-form pose from
# the marking edges, sensitivity study; the feature extraction adds itself).
calbench_module(cal_needle
  SOURCES needle_pose.cc sensitivity.cc
  DEPS cal_geometry cal_camera Ceres::ceres)
