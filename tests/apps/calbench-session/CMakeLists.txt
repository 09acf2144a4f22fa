calbench_test(calbench_session_test SOURCES session_test.cc DEPS calbench_session_support)
# The argument test runs the built program (no stage runs in it).
add_dependencies(calbench_session_test calbench-session)
