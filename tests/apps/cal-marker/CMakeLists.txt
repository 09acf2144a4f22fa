# Runs the cal-marker binary (built first) on the marker fixtures and on
# small simulated ridge recordings, and checks it against the library.
calbench_test(cal_marker_app_test SOURCES app_test.cc DEPS cal_marker cal_report rigs_display)
add_dependencies(cal_marker_app_test cal-marker)
