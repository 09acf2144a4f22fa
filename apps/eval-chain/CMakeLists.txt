# eval-chain: evaluate a recorded chain log, or run a live protocol
# (rigs/protocol/chain_run.h) and evaluate its log the same way. The support
# library holds everything but main(), for the app's tests and the session.
calbench_module(eval_chain_app_support
  SOURCES report_page.cc live_run.cc
  DEPS app_common cal_chain cal_io cal_report rigs_display rigs_protocol rigs_protocol_robot_chain rigs_protocol_needle rigs_protocol_stage_steps fmt::fmt)
calbench_app(eval-chain SOURCES main.cc DEPS eval_chain_app_support)
