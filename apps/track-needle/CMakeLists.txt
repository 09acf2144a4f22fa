# track-needle: the needle tracker (issue 14). The calibration is read
# through calbench::tracker (libcalbench_tracker.so), the package an outside
# tracker links: calibration.cc uses only its headers, and the package comes
# first on the link line so that its shared object, not the static cal_io /
# cal_geometry / lens-model copies the other modules carry, provides those
# symbols (CalibrationLibrary() reports which one did).
calbench_module(track_needle_calibration SOURCES calibration.cc DEPS calbench::tracker ${CMAKE_DL_LIBS})
calbench_module(track_needle_app_support
  SOURCES tracking.cc frames.cc report.cc
  DEPS track_needle_calibration cal_needle rigs_camera cal_report)
calbench_app(track-needle SOURCES main.cc DEPS calbench::tracker track_needle_app_support rigs_display)
