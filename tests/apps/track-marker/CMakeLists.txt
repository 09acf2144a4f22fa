# Runs the track-marker binary (built first) on short simulated sequences
# of the volume twin and checks its rows against the truth they carry.
calbench_test(track_marker_app_test SOURCES app_test.cc DEPS cal_marker cal_io cal_report rigs_display Eigen3::Eigen nlohmann_json::nlohmann_json)
add_dependencies(track_marker_app_test track-marker)
