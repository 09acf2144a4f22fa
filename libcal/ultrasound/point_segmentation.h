// The needle's point in a B-mode image (issue 15, the needle paper's
// water-bath test): where a needle crosses the image plane it appears as a
// bright, speckled blob ("a cloud of pixels"); the paper clicked its centre,
// this finds it.
//
// The image is smoothed by a Gaussian (smoothing_mm, about the speckle's
// size, so an echo broken up by interference stays one blob),
// the brightest smoothed pixel of the search window is the blob's peak and
// the window's median grey level its background. The blob is the pixels
// 4-connected to the peak whose smoothed grey exceeds background +
// blob_fraction (peak - background); its centre is their centroid weighted
// by the smoothed grey above that level (sub-pixel, unbiased for a
// symmetric blob), and image-frame millimetres are (u s_u, v s_v) with the
// image-to-transducer calibration's pixel spacing (the image plane z = 0).
//
// Refused, with the reason (found = false), never a guess:
//  - no echo: the peak is less than min_contrast_grey above the background;
//  - an echo too large for a needle's cross-section (over max_blob_mm2:
//    a wall, a face, a reverberation);
//  - an echo cut by the window's or image's edge (its centre would be biased);
//  - two echoes: another pixel outside the blob, farther than
//    second_echo_distance_mm from its centre, brighter than background +
//    second_echo_fraction (peak - background).
// The work is bounded: one smoothing, a histogram and one flood fill over
// the window.
#pragma once

#include <Eigen/Core>

#include <string>

#include "libcal/camera/image.h"

namespace calbench {

struct PointSegmentationOptions {
  // Search window [u_min, u_max] x [v_min, v_max], pixels, inclusive;
  // u_max or v_max < 0: to the image's last column / row.
  int u_min = 0, v_min = 0, u_max = -1, v_max = -1;
  double smoothing_mm = 0.2;          // Gaussian sigma before the peak search (mean of the two spacings)
  double min_contrast_grey = 60;      // the smoothed peak above the window's median
  double blob_fraction = 0.5;         // the blob's level between background and peak
  double max_blob_mm2 = 16;           // a 1.3 mm needle at 42 deg with a 1 mm beam: ~2-4 mm^2
  double second_echo_fraction = 0.8;  // a second, separate echo this bright: ambiguous
  double second_echo_distance_mm = 2; // ... this far from the blob (nearer: a piece of the same echo)
};

struct PointSegmentation {
  bool found = false;
  std::string reason;                               // found == false: why
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();  // (u, v), sub-pixel
  Eigen::Vector2d image_mm = Eigen::Vector2d::Zero();  // (u s_u, v s_v): image frame, z = 0
  double peak_grey = 0;        // smoothed
  double background_grey = 0;  // the window's median
  int blob_pixels = 0;
  double blob_area_mm2 = 0;
  // The blob's weighted second moments about its centre (mm^2): its
  // extent (lateral, axial), for the report and for judging an echo.
  Eigen::Matrix2d spread_mm2 = Eigen::Matrix2d::Zero();
};

// pixel_spacing_mm: (s_u, s_v), the image-to-transducer calibration's.
// Throws std::invalid_argument for an empty image, a spacing that is not
// positive and finite, a window outside the image or empty, or options out
// of range (naming them).
PointSegmentation SegmentNeedlePoint(const ImageU8& image, const Eigen::Vector2d& pixel_spacing_mm,
                                     const PointSegmentationOptions& options = {});

}  // namespace calbench
