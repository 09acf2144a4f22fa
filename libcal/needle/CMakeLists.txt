# cal_needle: the needle tracker of Najafi et al. 2015: feature extraction
# from the camera image, the closed-form pose from the marking edges, the
# sensitivity study.
calbench_module(cal_needle
  SOURCES needle_pose.cc sensitivity.cc
          feature_extraction.cc smooth_differentiator.cc
  DEPS cal_geometry cal_camera Ceres::ceres)
