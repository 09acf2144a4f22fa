// Calibration-target detection: chessboards (OpenCV) and AprilGrids
// (AprilTag 3.3), both reported as one BoardDetection, the form the
// intrinsics solvers and mrcal's corners.vnl share.
//
// Object frame of every target: x along a row of corners, y along a
// column, z = 0 on the target plane, millimetres. Corner i of a
// BoardDetection is the object point TargetPoints(...)[i].
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/camera/lens_model.h"

namespace calbench {

// A chessboard with cols x rows INNER corners (OpenCV's and mrcal's
// object_width_n x object_height_n), square edge spacing_mm.
struct ChessboardSpec {
  int cols = 0;
  int rows = 0;
  double spacing_mm = 0;
};

// A Kalibr AprilGrid of tag36h11 tags: tags_x x tags_y tags, ids row by row
// from first_id, tag edge tag_size_mm (the black border's outer edge) and
// a gap of spacing_ratio * tag_size_mm between tags. Corner id of corner k
// (0..3: bottom-left, bottom-right, top-right, top-left) of tag t is
// 4 * (t - first_id) + k, as in Kalibr.
struct AprilGridSpec {
  int tags_x = 0;
  int tags_y = 0;
  double tag_size_mm = 0;
  double spacing_ratio = 0.3;
  int first_id = 0;
  int NumCorners() const { return 4 * tags_x * tags_y; }
};

// Detected corners of one view. pixels[i] is meaningful only if
// weights[i] > 0; a weight is the inverse of the corner's expected noise
// scale (1 = nominal, 0.5 = twice as noisy; mrcal's 2^-level).
struct BoardDetection {
  ImagerSize imager;
  std::vector<Eigen::Vector2d> pixels;
  std::vector<double> weights;

  int NumValid() const;
  bool IsValid(std::size_t i) const { return weights[i] > 0; }
};

// Object points of a chessboard, row by row (OpenCV's order).
std::vector<Eigen::Vector3d> TargetPoints(const ChessboardSpec& board);
// Object points of an AprilGrid, indexed by Kalibr corner id. Kalibr's
// frame: origin at tag first_id's bottom-left corner, x right, y up.
std::vector<Eigen::Vector3d> TargetPoints(const AprilGridSpec& grid);

// Chessboard corners: located by OpenCV (SearchChessboard, opencv_api.h:
// findChessboardCornersSB, then the classic detector behind its fast
// check, each call bounded and the time budget
// checked between them), then refined to the point of symmetry of each
// saddle (saddle_refinement.h); all weights 1. No detection if the whole
// board is not found: a partial chessboard has no unambiguous corner
// labels. With quick_locator, the classic detector is tried first (tens
// of ms per frame against ~0.3 s for findChessboardCornersSB): for live
// views and Monte Carlo runs. The refined corners do not depend on which
// detector located them.
struct ChessboardDetectOptions {
  bool quick_locator = false;
  // Per-image wall-time budget, s: no further locator starts after it
  // (one that is running finishes; see SearchChessboard for their sizes).
  double budget_s = 4.0;
};

// What happened to one image: the detection, or why there is none.
struct ChessboardOutcome {
  std::optional<BoardDetection> detection;
  bool budget_exceeded = false;  // not found before the budget ran out
  std::string refusal;           // non-empty: the image could not be searched, and why
  double seconds = 0;            // wall time of the whole detection
  // "board found", "board NOT FOUND", "budget of 4 s exceeded, board not found", or the refusal.
  std::string Describe(const ChessboardDetectOptions& options) const;
};
ChessboardOutcome DetectChessboardReported(const ImageU8& image, const ChessboardSpec& board,
                                           const ChessboardDetectOptions& options = {});
// The detection alone.
std::optional<BoardDetection> DetectChessboard(const ImageU8& image, const ChessboardSpec& board,
                                              const ChessboardDetectOptions& options = {});

// AprilGrid corners indexed by Kalibr corner id (grid.NumCorners()
// entries), partial views allowed: corners of undetected tags get weight 0.
// libapriltag finds and decodes the tags. On a grid without corner squares
// a tag corner is an L-corner, which cornerSubPix pulls towards the black
// square under blur, and libapriltag's own quad corners are biased under
// blur and perspective; by default (refine_edges) every tag's corners are
// therefore re-fitted from its four outer border edges (RefineTagCorners,
// tag_corners.h), and a tag whose refinement fails or moves a corner by
// more than 2 px is dropped. Measured on the ray-traced twin's 25-view
// acceptance set: libapriltag 0.093 px RMS (worst tag 0.31 px), refined
// 0.029 px (worst tag 0.095 px), 679 of 688 tags kept. For grids printed
// with Kalibr's corner squares, where every tag corner is a saddle point
// (and the edge fit's white gap is not white), subpixel_saddles refines
// with cornerSubPix in a window scaled to the tag's size instead,
// dropping tags whose corners move by more than a quarter of the tag edge.
// Tags with a corner within 3 px of the image border are dropped (their
// quads fit a cut border). nullopt if no tag is found.
struct AprilGridDetectOptions {
  bool subpixel_saddles = false;
  bool refine_edges = true;  // false: libapriltag's corners as they are
  double quad_decimate = 1.0;  // 2 is ~3x faster, ~0.02 px less accurate
};
std::optional<BoardDetection> DetectAprilGrid(const ImageU8& image, const AprilGridSpec& grid,
                                             const AprilGridDetectOptions& options = {});

}  // namespace calbench
