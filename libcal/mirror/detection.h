// Finding both boards of a mirror image: the mirror board (seen directly)
// and the transducer board (seen in the mirror, mirror-imaged). A
// chessboard detector is indifferent to the mirror imaging; the labelling
// that the flip implies is fixed later (board_labelling.h).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>
#include <span>
#include <string>

#include "libcal/camera/image.h"
#include "libcal/mirror/board_labelling.h"
#include "libcal/mirror/closed_form.h"

namespace calbench {

// kQuick: OpenCV's classic detector behind its fast check (~0.1 s per
// board). kThorough: falls back to FindChessboardCorners
// (findChessboardCornersSB) when the quick one fails, which finds harder
// boards but costs ~0.3-1.5 s per megapixel image; both are bounded on any
// image (opencv_api.h). Either way the corners are refined to each
// saddle's point of symmetry.
enum class DetectionEffort { kQuick, kThorough };

// Detects the mirror board, masks it out, then detects the transducer
// board: masking keeps the smaller board's search from locking onto a
// sub-grid of the larger board. Corners are in detector order.
RawMirrorView DetectMirrorView(const ImageU8& image, const ChessboardGrid& mirror_board,
                               const ChessboardGrid& transducer_board, std::string name,
                               DetectionEffort effort = DetectionEffort::kQuick);

// One board's corners in detector order: OpenCV's quick classic detector
// (with kThorough, FindChessboardCorners (findChessboardCornersSB) when that fails),
// refined to each saddle's point of symmetry (RefineChessboardSaddles).
std::optional<std::vector<Eigen::Vector2d>> FindBoardCorners(const ImageU8& image, int cols,
                                                             int rows, DetectionEffort effort);

// Paints the quadrilateral spanned by a detected cols x rows corner grid,
// grown by margin_squares squares beyond the outer corners, with `value`.
void MaskCornerGrid(std::span<const Eigen::Vector2d> corners, int cols, int rows,
                    double margin_squares, std::uint8_t value, ImageU8* image);

}  // namespace calbench
