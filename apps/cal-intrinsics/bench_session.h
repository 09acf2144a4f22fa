// The interactive bench session of cal-intrinsics (--bench sim): tells the
// operator which pose to show next, rejects blurred or duplicate views,
// shows image coverage and progress, and stops when the projection
// uncertainty at the image centre reaches the target. With the simulated
// twin, the "operator" is the pose generator and the camera the ray-traced
// SimulatedCamera (the needle paper's camera); a real camera is not
// supported yet.
#pragma once

#include "libcal/intrinsics/intrinsics_problem.h"

namespace calbench {

struct BenchOptions {
  int max_views = 30;
  int min_views = 8;                // before the uncertainty can stop the session
  double target_sigma_px = 0.15;    // centre projection uncertainty (mean-frames, infinity)
  double min_coverage = 0.7;        // fraction of coverage cells with corners
  double duplicate_px = 15;         // mean corner motion below this = same view
  double blur_fraction = 0.5;       // sharpness below this x the first view's = blurred
  std::uint64_t seed = 1;
};

// Runs the session, printing to stdout; returns the accepted views as a
// problem for the solver. Throws IntrinsicsError if too few views result.
IntrinsicsProblem RunSimulatedBench(const CalibrationTarget& target, const IntrinsicsOptions& solve,
                                    const BenchOptions& options);

}  // namespace calbench
