#include "libcal/intrinsics/target.h"

#include <cmath>

namespace calbench {

CalibrationTarget MakeTarget(const ChessboardSpec& board) {
  if (board.cols < 2 || board.rows < 2 || !(board.spacing_mm > 0)) {
    throw std::invalid_argument("chessboard needs >= 2 x 2 inner corners and a positive spacing");
  }
  CalibrationTarget t;
  t.spec = board;
  t.points = TargetPoints(board);
  t.grid_width_n = board.cols;
  t.grid_height_n = board.rows;
  t.grid_spacing_mm = board.spacing_mm;
  for (int i = 0; i < board.cols * board.rows; ++i) t.grid_index.push_back(i);
  return t;
}

CalibrationTarget MakeTarget(const AprilGridSpec& grid) {
  if (grid.tags_x < 1 || grid.tags_y < 1 || !(grid.tag_size_mm > 0) || grid.spacing_ratio < 0) {
    throw std::invalid_argument("AprilGrid needs >= 1 x 1 tags, a positive tag size and a gap >= 0");
  }
  // Smallest n such that the gap is a whole number of tag_size / n.
  int n = 1;
  for (; n <= 20; ++n) {
    const double gap_units = grid.spacing_ratio * n;
    if (std::abs(gap_units - std::round(gap_units)) < 1e-6) break;
  }
  if (n > 20) {
    throw std::invalid_argument("AprilGrid spacing ratio " + std::to_string(grid.spacing_ratio) +
                                " has no common grid with the tag edge (needs k/n, n <= 20)");
  }
  const int gap = int(std::lround(grid.spacing_ratio * n));
  CalibrationTarget t;
  t.spec = grid;
  t.points = TargetPoints(grid);
  t.grid_spacing_mm = grid.tag_size_mm / n;
  t.grid_width_n = grid.tags_x * (n + gap) - gap + 1;
  t.grid_height_n = grid.tags_y * (n + gap) - gap + 1;
  for (const Eigen::Vector3d& p : t.points) {
    const int col = int(std::lround(p.x() / t.grid_spacing_mm));
    const int row = int(std::lround(p.y() / t.grid_spacing_mm));
    t.grid_index.push_back(row * t.grid_width_n + col);
  }
  return t;
}

}  // namespace calbench
