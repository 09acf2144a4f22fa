# cal-marker: passive echogenic markers (issue 12): design analysis, the
# theta/t solve and the marker shape calibration. The support library holds
# everything but main(), for the app's tests and the session stage.
calbench_module(cal_marker_app_support
  SOURCES app_common.cc analyze.cc solve.cc calibrate.cc
  DEPS app_common cal_marker rigs_protocol_marker cal_io cal_report rigs_display fmt::fmt)
calbench_app(cal-marker SOURCES main.cc DEPS cal_marker_app_support)
target_compile_definitions(cal_marker_app_support PRIVATE
    CALBENCH_VERSION="${PROJECT_VERSION}" CALBENCH_GIT_HASH="${CALBENCH_GIT_HASH}")
