# rigs_marker: the simulated marker shape-calibration bench (issue 12): the
# marker twin (true shape, acoustic shift), the ridge measurement model and
# where the robot puts the shaft.
calbench_module(rigs_marker
  SOURCES marker_twin.cc shaft_placement.cc
  DEPS cal_marker cal_geometry rigs_motion Eigen3::Eigen)
