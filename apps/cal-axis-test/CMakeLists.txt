calbench_app(cal-axis-test SOURCES main.cc DEPS rigs_protocol cal_io)
