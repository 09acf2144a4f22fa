# cal-wedge: ultrasound image-to-transducer calibration (issue 11). The
# support library holds everything but main(), for the app's tests.
calbench_module(cal_wedge_app_support
  SOURCES calibrate.cc report.cc
  DEPS app_common rigs_protocol_wedge cal_ultrasound cal_camera cal_io cal_report)
calbench_app(cal-wedge SOURCES main.cc DEPS cal_wedge_app_support rigs_display)
