foreach(t run_log bench runner iso230_run)
  calbench_test(rigs_protocol_${t}_test SOURCES ${t}_test.cc DEPS rigs_protocol cal_io)
endforeach()

# Runs the cal-axis-test binary (built first).
calbench_test(rigs_protocol_app_test SOURCES app_test.cc DEPS rigs_protocol)
add_dependencies(rigs_protocol_app_test cal-axis-test)
target_compile_definitions(rigs_protocol_app_test PRIVATE
    CALBENCH_AXIS_TEST_APP="$<TARGET_FILE:cal-axis-test>")

calbench_test(rigs_protocol_wedge_protocol_test SOURCES wedge_protocol_test.cc DEPS rigs_protocol_wedge cal_io)
calbench_test(rigs_protocol_marker_protocol_test SOURCES marker_protocol_test.cc DEPS rigs_protocol_marker cal_io)
calbench_test(rigs_protocol_robot_chain_protocol_test SOURCES robot_chain_protocol_test.cc
  DEPS rigs_protocol_robot_chain cal_chain cal_marker cal_io)

# The needle protocols on the simulated needle bench (issue 15).
foreach(t needle_bench grid_protocol pivot_protocol)
  calbench_test(rigs_protocol_${t}_test SOURCES ${t}_test.cc DEPS rigs_protocol_needle cal_io)
endforeach()
calbench_test(rigs_protocol_stage_steps_protocol_test SOURCES stage_steps_protocol_test.cc
              DEPS rigs_protocol_stage_steps cal_io)
# Why the needle benches' frames are (not) tracked: truth vs tracker (issue 15).
calbench_test(rigs_protocol_needle_view_diag_test SOURCES needle_view_diag_test.cc DEPS rigs_protocol_needle cal_io)
