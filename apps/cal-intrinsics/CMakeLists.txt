calbench_app(cal-intrinsics
  SOURCES main.cc
  DEPS cal_intrinsics cal_io fmt::fmt)
