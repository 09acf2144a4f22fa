# Runs the cal-marker binary (built first) on the marker fixtures and on
# small simulated ridge recordings, and checks it against the library; the
# volume tests record a small run of the volume-twin bench with the protocol.
calbench_test(cal_marker_app_test SOURCES app_test.cc DEPS cal_marker cal_report rigs_display rigs_protocol_marker)
add_dependencies(cal_marker_app_test cal-marker)
