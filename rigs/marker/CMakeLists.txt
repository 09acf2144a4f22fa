# rigs_marker: the simulated marker shape-calibration bench (issue 12): the
# marker twin (true shape, acoustic shift), the ridge measurement model and
# where the robot puts the shaft; the volume ridge source (the volume twin
# rendered and measured by the marker tracker's segmentation and detection).
calbench_module(rigs_marker
  SOURCES marker_twin.cc shaft_placement.cc volume_ridge_source.cc
  DEPS cal_marker cal_geometry rigs_motion rigs_ultrasound Eigen3::Eigen)
