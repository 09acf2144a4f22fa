// The interactive bench session of cal-intrinsics (--bench sim): tells the
// operator which pose to show next, rejects blurred or duplicate views,
// shows image coverage and progress, and stops when the projection
// uncertainty at the image centre reaches the target. With the simulated
// twin, the "operator" is the pose generator and the camera the ray-traced
// SimulatedCamera (the needle paper's camera). With a real camera
// (RunCameraBench) a person shows the poses and presses Enter to grab.
#pragma once

#include <istream>

#include "libcal/intrinsics/intrinsics_problem.h"
#include "rigs/camera/camera.h"

namespace calbench {

struct BenchOptions {
  int max_views = 30;
  int min_views = 8;                // before the uncertainty can stop the session
  double target_sigma_px = 0.15;    // centre projection uncertainty (mean-frames, infinity)
  double min_coverage = 0.7;        // fraction of coverage cells with corners
  double duplicate_px = 15;         // mean corner motion below this = same view
  double blur_fraction = 0.5;       // sharpness below this x the first view's = blurred
  std::uint64_t seed = 1;
  // Simulated operator mistakes, to exercise the rejections (0 = off):
  // once the given number of views has been accepted, the operator shows
  // the last accepted pose again (a duplicate), or shows the next pose
  // out of focus (optical blur inject_blur_sigma_px) before showing it
  // sharp. Blur is judged against the first accepted view, so
  // inject_blur_after must be >= 1 to be caught.
  int inject_duplicate_after = 0;
  int inject_blur_after = 0;
  double inject_blur_sigma_px = 4;
};

// Runs the session, printing to stdout; returns the accepted views as a
// problem for the solver. Throws IntrinsicsError if too few views result.
IntrinsicsProblem RunSimulatedBench(const CalibrationTarget& target, const IntrinsicsOptions& solve,
                                    const BenchOptions& options);

// The same session with a real camera: each step prints the pose to show
// (from the pose generator on a nominal pinhole of nominal_focal_px) and
// waits for a line on operator_input: empty = grab, "q" or end of input =
// stop. Throws rigs::DeviceError if the camera stops delivering frames.
IntrinsicsProblem RunCameraBench(Camera& camera, const CalibrationTarget& target,
                                 const IntrinsicsOptions& solve, const BenchOptions& options,
                                 double nominal_focal_px, std::istream& operator_input);

}  // namespace calbench
