calbench_module(rigs_protocol
  SOURCES device_set.cc protocol.cc run_log.cc runner.cc iso230_protocol.cc bench.cc
  DEPS rigs_motion rigs_gpiod rigs_camera cal_accuracy cal_io nlohmann_json::nlohmann_json)

# The wedge acquisition (ultrasound twin + tracker) in a module of its own,
# so the stage tools do not link the B-mode twin.
calbench_module(rigs_protocol_wedge
  SOURCES wedge_protocol.cc
  DEPS rigs_protocol rigs_tracking rigs_ultrasound cal_camera cal_ultrasound)

# The marker shape-calibration bench (robot + roll axis + marker twin).
calbench_module(rigs_protocol_marker
  SOURCES marker_protocol.cc
  DEPS rigs_protocol rigs_marker cal_marker cal_io)

# The needle paper's accuracy protocols (issue 15): the simulated needle
# bench (camera twin + the needle tracker of rigs/tracking) and the grid and
# pivot protocols on it. needle_tracker first: see rigs/tracking.
calbench_module(rigs_protocol_needle
  SOURCES needle_bench.cc grid_protocol.cc pivot_protocol.cc
  DEPS needle_tracker rigs_protocol rigs_camera cal_needle cal_chain cal_camera cal_io)

# The robot-chain accuracy protocol (robot twin + volume twin + marker
# tracker -> chain log -> chain evaluation).
calbench_module(rigs_protocol_robot_chain
  SOURCES robot_chain_protocol.cc
  DEPS rigs_protocol rigs_marker rigs_ultrasound cal_marker cal_chain cal_io)

# The needle paper's water-bath test (stage-steps): the needle bench's
# camera and tracker, the B-mode twin's needle echo and the point
# segmentation. rigs_protocol_needle first (the tracker package, see above).
calbench_module(rigs_protocol_stage_steps
  SOURCES stage_steps_protocol.cc
  DEPS rigs_protocol_needle rigs_protocol_wedge cal_ultrasound_point cal_chain cal_io)
