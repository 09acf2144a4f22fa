// Every AprilTag library call in calbench goes through this file (AprilTag
// 3.3, libapriltag-dev), so that a library change touches one place.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

#include "libcal/camera/image.h"

namespace calbench {

// One decoded tag. corners are in the AprilTag library's order, which is
// also Kalibr's: bottom-left, bottom-right, top-right, top-left as seen on
// an upright tag (counter-clockwise in the tag frame with y up). They are
// the library's own (edge-refined) estimates, not yet sub-pixel refined,
// converted to calbench's pixel convention (centres at integers).
struct AprilTagDetection {
  int id = -1;
  std::array<Eigen::Vector2d, 4> corners;
  int hamming = 0;               // corrected bit errors
  double decision_margin = 0.0;  // library's confidence measure
};

struct AprilTagOptions {
  // > 1 detects quads on a decimated image: faster, coarser corners (they
  // are re-refined on the full image by the caller anyway).
  double quad_decimate = 2.0;
  // Rejects detections with more corrected bits than this; 0 is safest for
  // calibration (a wrong id silently corrupts the solve).
  int max_hamming = 0;
  int threads = 1;
};

// Detects tag36h11 tags. Thread-safe (a detector is created per call).
std::vector<AprilTagDetection> DetectTag36h11(const ImageU8& image,
                                              const AprilTagOptions& options = {});

}  // namespace calbench
