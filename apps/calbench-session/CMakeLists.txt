# The support library holds everything but main(), so that the session's
# tests drive the same code (argument checks, goals, report, seeds).
calbench_module(calbench_session_support
  SOURCES stages.cc report.cc seeds.cc sim_targets.cc tools.cc stage_camera.cc stage_mirror.cc
          stage_axis.cc stage_wedge.cc stage_marker.cc stage_chain.cc
  DEPS calbench::cal calbench::rigs rigs_protocol_wedge rigs_protocol_marker rigs_protocol_needle cal_mirror_app_support cal_marker_app_support nlohmann_json::nlohmann_json)
target_compile_definitions(calbench_session_support PRIVATE
    CALBENCH_VERSION="${PROJECT_VERSION}" CALBENCH_GIT_HASH="${CALBENCH_GIT_HASH}")
calbench_app(calbench-session SOURCES main.cc DEPS calbench_session_support)
# The session drives the tools as processes: apps/CMakeLists.txt makes it
# depend on them once every app's target exists.
