// A planar calibration target as the intrinsics solvers see it: the object
// points of the detector's corners and the regular grid mrcal optimises.
#pragma once

#include <Eigen/Core>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

#include "libcal/camera/detection.h"

namespace calbench {

struct CalibrationTarget {
  std::variant<ChessboardSpec, AprilGridSpec> spec;
  // Object point of detection corner i (BoardDetection::pixels[i]), mm.
  std::vector<Eigen::Vector3d> points;
  // mrcal models a board as a regular width_n x height_n grid with one
  // spacing. A chessboard is that grid; an AprilGrid's corners are a subset
  // of a finer grid whose spacing divides both the tag edge and the gap,
  // so that mrcal (and its board-warp model) can be used unchanged.
  int grid_width_n = 0;
  int grid_height_n = 0;
  double grid_spacing_mm = 0;
  // Grid index (row * grid_width_n + col) of detection corner i.
  std::vector<int> grid_index;

  int NumCorners() const { return int(points.size()); }
  bool IsChessboard() const { return std::holds_alternative<ChessboardSpec>(spec); }
};

// Throws std::invalid_argument for non-positive sizes.
CalibrationTarget MakeTarget(const ChessboardSpec& board);
// Throws std::invalid_argument for non-positive sizes or if the tag edge
// and the gap have no common divisor of at least 1/20 of the tag edge
// (e.g. spacing_ratio 0.3 gives a grid of tag_size / 10).
CalibrationTarget MakeTarget(const AprilGridSpec& grid);

}  // namespace calbench
