calbench_module(rigs_ultrasound
  SOURCES bmode_twin.cc volume_twin.cc
  DEPS cal_ultrasound cal_marker cal_io cal_geometry rigs_motion)
