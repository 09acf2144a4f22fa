calbench_module(rigs_protocol
  SOURCES device_set.cc protocol.cc run_log.cc runner.cc iso230_protocol.cc bench.cc
  DEPS rigs_motion rigs_gpiod rigs_camera cal_accuracy cal_io nlohmann_json::nlohmann_json)
