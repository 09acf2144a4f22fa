#include "apps/calbench-session/sim_targets.h"

namespace calbench::session {

TargetPattern ToPattern(const Target& target) {
  if (const auto* board = std::get_if<Chessboard>(&target)) {
    ChessboardPattern p;
    p.inner_cols = board->inner_cols;
    p.inner_rows = board->inner_rows;
    p.square_mm = board->square_size;
    p.margin_mm = board->margin.value_or(board->square_size);
    return p;
  }
  const auto& grid = std::get<AprilGrid>(target);
  AprilGridPattern p;
  p.tag_cols = grid.tag_cols;
  p.tag_rows = grid.tag_rows;
  p.tag_size_mm = grid.tag_size;
  p.tag_spacing_ratio = grid.tag_spacing;
  p.first_id = grid.first_tag_id;
  if (grid.margin) p.margin_mm = *grid.margin;
  return p;
}

}  // namespace calbench::session
