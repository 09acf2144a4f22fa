# eval-chain: evaluate a recorded chain log, or run a live protocol
# (rigs/protocol/chain_run.h) and evaluate its log the same way.
calbench_app(eval-chain
  SOURCES main.cc report_page.cc live_run.cc ${PROJECT_SOURCE_DIR}/apps/cal-intrinsics/outputs.cc
  DEPS cal_chain cal_io cal_report rigs_display rigs_protocol fmt::fmt)
