#include "apps/calbench-session/session.h"

namespace calbench::session {

std::vector<Stage> AllStages() {
  return {
      {"camera-intrinsics", "render a calibration set of the tracking camera and calibrate it",
       RunCameraSessionStage},
      {"camera-to-transducer", "mirror-based camera-to-transducer calibration (needle paper)",
       RunMirrorStage},
      {"axis-tests", "ISO 230-2 positioning tests of the bench's linear stages", RunAxisStage},
  };
}

}  // namespace calbench::session
