# track-marker: the marker tracker over a volume sequence (issue 13). The
# support library holds everything but main(), for the app's tests.
calbench_module(track_marker_app_support
  SOURCES sequence.cc output.cc report.cc
  DEPS app_common cal_marker cal_ultrasound cal_io cal_report)
calbench_app(track-marker SOURCES main.cc DEPS track_marker_app_support rigs_ultrasound rigs_display)
