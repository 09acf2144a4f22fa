# track-needle: the needle tracker (issue 14). The tracking pipeline and the
# calibration loader are in rigs/tracking (needle_tracker), shared with the
# accuracy protocols that measure this tracker.
calbench_module(track_needle_app_support
  SOURCES frames.cc report.cc
  DEPS needle_tracker rigs_camera cal_report)
calbench_app(track-needle SOURCES main.cc DEPS calbench::tracker track_needle_app_support rigs_display)
