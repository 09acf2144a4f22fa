# Runs the track-needle binary (built first) on calibration documents and
# edge points made here, a simulated frame and the sensitivity study.
calbench_test(track_needle_app_test SOURCES app_test.cc DEPS track_needle_app_support cal_io)
add_dependencies(track_needle_app_test track-needle)
