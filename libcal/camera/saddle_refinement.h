// Sub-pixel chessboard corners by point symmetry.
//
// Around a chessboard corner the printed pattern is point-symmetric: in
// pattern coordinates centred on the corner, the intensity at offset s
// equals the intensity at -s. Any symmetric blur (optics, pixel-area
// integration) keeps that symmetry, so the corner is the point about which
// the image is most symmetric once the local perspective is taken out.
// This is the feature refinement of Schöps, Larsson, Pollefeys and Sattler,
// "Why having 10,000 parameters in your camera model is better than
// twelve" (CVPR 2020): it needs no model of the blur or of the edges, and
// unlike cornerSubPix (orthogonality of gradients in a pixel window) it is
// not pulled off the corner by perspective, blur or lens distortion.
//
// Here the local perspective and lens distortion are a quadratic map fitted
// to the corner's grid neighbours, the unknowns are the corner position and a linear brightness
// gradient across the window (vignetting, uneven light: without it a
// brightness slope along one edge shifts the corner across the other),
// solved by Gauss-Newton on bicubic-interpolated intensities.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <vector>

#include "libcal/camera/image.h"

namespace calbench {

struct SaddleRefinementOptions {
  // Window half-size in squares. Below 0.5 the window stays inside the four
  // squares that meet at the corner, where the pattern is exactly
  // symmetric; the blur's reach beyond it is what the margin is for.
  double half_window_squares = 0.4;
  // Spacing of the symmetric sample pairs in the image (px); the window is
  // sampled with at least 8 x 8 points.
  double sample_spacing_px = 0.7;
  // Gaussian pre-smoothing (px), see saddle_refinement.cc; 0 = none.
  double smoothing_sigma_px = 1.0;
  int max_iterations = 30;
  double convergence_px = 1e-4;
  // Refinements of the whole grid: each pass re-fits the local homographies
  // to the previous pass's corners.
  int passes = 2;
};

// Refines one corner. H_pixel_pattern maps pattern coordinates in squares,
// with the corner at the origin and the neighbours at unit offsets, to
// pixels (pixel centres at integer coordinates); it is used for the shape
// of the window, the start is H_pixel_pattern applied to (0, 0). nullopt
// if the window leaves the image, the solve does not converge or the
// corner moves by more than a quarter of a square (not a saddle there).
std::optional<Eigen::Vector2d> RefineSaddle(const ImageU8& image,
                                            const Eigen::Matrix3d& H_pixel_pattern,
                                            const SaddleRefinementOptions& options = {});

struct SaddleRefinementStats {
  int refined = 0;  // corners moved to their symmetric point
  int kept = 0;     // corners left where they were (RefineSaddle failed)
};

// Refines the corners of a cols x rows grid (row by row, OpenCV's order,
// cols and rows >= 3) in place, each with the quadratic map of its nearest
// 3 x 3 block of corners. Corners that cannot be refined keep their input
// position.
SaddleRefinementStats RefineChessboardSaddles(const ImageU8& image, int cols, int rows,
                                              std::vector<Eigen::Vector2d>* corners,
                                              const SaddleRefinementOptions& options = {});

}  // namespace calbench
