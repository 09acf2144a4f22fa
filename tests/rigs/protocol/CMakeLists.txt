foreach(t run_log bench runner iso230_run)
  calbench_test(rigs_protocol_${t}_test SOURCES ${t}_test.cc DEPS rigs_protocol cal_io)
endforeach()
