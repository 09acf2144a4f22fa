calbench_app(calbench-session
  SOURCES main.cc stages.cc report.cc sim_targets.cc tools.cc stage_camera.cc stage_mirror.cc stage_axis.cc
  DEPS calbench::cal calbench::rigs nlohmann_json::nlohmann_json)
# The session drives the tools as processes; build them with it.
foreach(tool cal-intrinsics cal-mirror cal-axis-test)
  if(TARGET ${tool})
    add_dependencies(calbench-session ${tool})
  endif()
endforeach()
