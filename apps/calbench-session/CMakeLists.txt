calbench_app(calbench-session
  SOURCES main.cc stages.cc report.cc sim_targets.cc stage_camera.cc
  DEPS calbench::cal calbench::rigs nlohmann_json::nlohmann_json)
