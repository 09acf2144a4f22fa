calbench_module(rigs_tracking
  SOURCES tracker.cc
  DEPS rigs_motion cal_geometry)

# The needle paper's tracker (issue 14): its calibration is read through
# calbench::tracker (libcalbench_tracker.so), the package an outside tracker
# links: needle_calibration.cc uses only its headers, and the package comes
# first on the link line so that its shared object, not the static cal_io /
# cal_geometry / lens-model copies the other modules carry, provides those
# symbols (CalibrationLibrary() reports which one did). track-needle and the
# needle accuracy protocols (rigs/protocol) use it.
calbench_module(needle_tracker_calibration SOURCES needle_calibration.cc DEPS calbench::tracker ${CMAKE_DL_LIBS})
calbench_module(needle_tracker
  SOURCES needle_tracking.cc
  DEPS needle_tracker_calibration cal_needle)
