#include "apps/calbench-session/session.h"

namespace calbench::session {

std::vector<Stage> AllStages() {
  return {
      {"camera-intrinsics", "render a calibration set of the tracking camera and calibrate it",
       RunCameraSessionStage},
  };
}

}  // namespace calbench::session
