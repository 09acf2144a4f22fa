// Sub-pixel refinement of AprilTag corners from the tag's four outer
// border edges.
//
// On an AprilGrid without corner squares every tag corner is an L-corner:
// the convex outer corner of the tag's black border on the white gap. Such
// a corner has no saddle for cornerSubPix to lock on to (it drifts towards
// the black under blur), and libapriltag's own quad corners, lines fitted
// to gradient pixels, are biased by a few tenths of a pixel under blur and
// strong perspective and cannot follow edges curved by lens distortion.
//
// This refinement fits each outer edge instead, away from the corners
// where the other edge interferes. Every pixel of a band along the edge
// (inside the black border cell, outside in the white gap) is fitted by
// the model of a blurred step edge
//
//   I(s, t) = B(s) + (W(s) - B(s)) * Phi((t - f(s)) / sigma)
//
// with s the coordinate along the edge, t the offset along its outward
// normal, f(s) = a0 + a1 s + a2 s^2 the edge curve (quadratic: the image of
// a straight edge through a smooth lens), B and W the black and white
// levels (linear in s: vignetting) and sigma the blur, by Levenberg-
// Marquardt with one round of outlier rejection. The 50 % level of a
// straight step blurred by any symmetric point-spread function (optics,
// pixel-area integration) lies exactly on the edge, so the fitted curve is
// unbiased under blur; the Gaussian profile only sets how pixels are
// weighted. Each corner is the intersection of its two edges' curves
// (Newton), which is where the printed corner projects.
//
// Pure computation on ImageU8: no global state, no printing; thread-safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <optional>

#include "libcal/camera/image.h"

namespace calbench {

// Geometry of the printed tag and limits of the refinement. Fractions are
// of the tag edge (the black border's outer edge).
struct TagCornerOptions {
  // Width of the black border: one of tag36h11's 8 cells. The fit stays
  // inside it (the data bits beyond may be white).
  double border_fraction = 1.0 / 8.0;
  // White space outside every edge before the next black: the AprilGrid's
  // gap between tags (spacing ratio 0.3; the grid's margin is at least as
  // wide).
  double gap_fraction = 0.3;
  // The band keeps this many blur sigmas from the inner border edge and
  // from the next tag's border, so that its pixels see one edge only.
  // A pixel 2 sigma from a white data bit is 2 % brighter than black; the
  // few of them shift the fitted black level by < 1 % of the contrast and
  // the edge by < 0.01 px, while a wider guard leaves no black pixels in
  // the border cell of a small or steeply tilted tag.
  double level_guard_sigmas = 2.0;
  // Along the edge the band keeps this many sigmas, and at least
  // min_corner_guard_px, from the adjacent outer edges: near the corner
  // the other edge's blur darkens the white side (by 0.1 % at 3 sigma).
  // Every pixel kept nearer the corner shortens the extrapolation to it:
  // on the acceptance set a 3 px floor gave 0.035 px RMS, 2 px 0.032 px
  // (rendered with 4 x 4 point samples per pixel).
  double corner_guard_sigmas = 3.0;
  double min_corner_guard_px = 2.0;
  // Blur assumed before the first fit (px), which places the first band;
  // the fit then estimates the blur and the next round re-places it.
  double initial_blur_sigma_px = 0.7;
  // Fit the curvature (lens distortion) of edges at least
  // min_curved_edge_px long; shorter edges are fitted straight. On a short
  // edge the distortion's sagitta is a few hundredths of a pixel (0.03 px
  // for a 40 px edge 600 px off-centre through the needle paper's lens,
  // k1 = -0.23), while the fitted curvature, extrapolated to the corners
  // past the guards, amplifies noise and the pixel grid's small periodic
  // edge errors. Measured on the 25-view acceptance set (tags 26-140 px):
  // edges >= 80 px curved 0.029 px RMS, >= 30 px 0.036 px, none 0.033 px.
  bool fit_curvature = true;
  double min_curved_edge_px = 80;
  // A refined corner further than this from libapriltag's (px) means the
  // fit locked on to something else: the tag is rejected.
  double max_corner_shift_px = 2.0;
  // Fit-and-reselect rounds (the band is re-placed around the refined
  // edges and blur).
  int rounds = 2;
};

// The refined corners of one tag, in the order given (libapriltag's and
// Kalibr's: bottom-left, bottom-right, top-right, top-left), pixel centres
// at integer coordinates.
struct RefinedTagCorners {
  std::array<Eigen::Vector2d, 4> corners;
  double blur_sigma_px = 0;    // mean fitted blur of the four edges
  double residual_grey = 0;    // RMS fit residual over all edges (grey levels)
};

// Refines the corners of one tag whose four corners initial are within
// ~1 px of the truth (libapriltag's detection). nullopt if the tag cannot
// be refined reliably: an edge band leaves the image or is too short or
// narrow to fit, an edge has too little contrast, a fit does not
// converge, its blur or curvature is implausible, or a corner moves more
// than max_corner_shift_px. Callers drop such tags rather than keep a
// doubtful corner.
std::optional<RefinedTagCorners> RefineTagCorners(const ImageU8& image,
                                                  const std::array<Eigen::Vector2d, 4>& initial,
                                                  const TagCornerOptions& options = {});

}  // namespace calbench
