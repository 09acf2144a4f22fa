# cal_needle: the needle tracker of Najafi et al. 2015 (feature extraction
# from the camera image; the closed-form pose adds itself).
calbench_module(cal_needle
  SOURCES feature_extraction.cc smooth_differentiator.cc
  DEPS cal_geometry cal_camera)
