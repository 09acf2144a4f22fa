# What the command-line programs share, so that each stays thin: progress
# lines, numbers in messages, the usage error, the outputs checked before
# the work (apps/cal-intrinsics/outputs.cc: CheckOutputPaths, CommitAll)
# and main()'s error report.
calbench_module(app_common
  SOURCES app.cc ${PROJECT_SOURCE_DIR}/apps/cal-intrinsics/outputs.cc
  DEPS cal_io cal_report rigs_display fmt::fmt)
