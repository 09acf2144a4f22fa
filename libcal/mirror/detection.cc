#include "libcal/mirror/detection.h"

#include <algorithm>
#include <array>
#include <cmath>

#include "libcal/camera/opencv_api.h"
#include "libcal/camera/saddle_refinement.h"

namespace calbench {
namespace {

// True if p is inside the convex quadrilateral q (either orientation).
bool InsideConvex(const std::array<Eigen::Vector2d, 4>& q, const Eigen::Vector2d& p) {
  int sign = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    const Eigen::Vector2d e = q[(i + 1) % 4] - q[i];
    const Eigen::Vector2d v = p - q[i];
    const double cross = e.x() * v.y() - e.y() * v.x();
    const int s = cross > 0 ? 1 : (cross < 0 ? -1 : 0);
    if (s == 0) continue;
    if (sign == 0) sign = s;
    if (s != sign) return false;
  }
  return true;
}

}  // namespace

std::optional<std::vector<Eigen::Vector2d>> FindBoardCorners(const ImageU8& image, int cols,
                                                             int rows, DetectionEffort effort) {
  auto corners = FindChessboardCornersQuick(image, cols, rows);
  if (!corners && effort == DetectionEffort::kThorough) corners = FindChessboardCorners(image, cols, rows);
  if (!corners) return std::nullopt;
  RefineChessboardSaddles(image, cols, rows, &*corners);
  return corners;
}

void MaskCornerGrid(std::span<const Eigen::Vector2d> corners, int cols, int rows,
                    double margin_squares, std::uint8_t value, ImageU8* image) {
  const auto at = [&](int c, int r) { return corners[std::size_t(r * cols + c)]; };
  // Grow each outer corner along the grid diagonal (perspective makes this
  // approximate, hence the margin is generous).
  const auto grow = [&](int c, int r, int dc, int dr) {
    return Eigen::Vector2d(at(c, r) + margin_squares * (at(c, r) - at(c + dc, r + dr)));
  };
  const int C = cols - 1, R = rows - 1;
  const std::array<Eigen::Vector2d, 4> quad{grow(0, 0, 1, 1), grow(C, 0, -1, 1),
                                            grow(C, R, -1, -1), grow(0, R, 1, -1)};
  double x0 = 1e18, x1 = -1e18, y0 = 1e18, y1 = -1e18;
  for (const auto& p : quad) {
    x0 = std::min(x0, p.x()), x1 = std::max(x1, p.x());
    y0 = std::min(y0, p.y()), y1 = std::max(y1, p.y());
  }
  const int xa = std::max(0, int(std::floor(x0))), xb = std::min(image->width - 1, int(std::ceil(x1)));
  const int ya = std::max(0, int(std::floor(y0))), yb = std::min(image->height - 1, int(std::ceil(y1)));
  for (int y = ya; y <= yb; ++y)
    for (int x = xa; x <= xb; ++x)
      if (InsideConvex(quad, {double(x), double(y)})) image->at(x, y) = value;
}

RawMirrorView DetectMirrorView(const ImageU8& image, const ChessboardGrid& mirror_board,
                               const ChessboardGrid& transducer_board, std::string name,
                               DetectionEffort effort) {
  RawMirrorView raw;
  raw.name = std::move(name);
  raw.mirror_board_px = FindBoardCorners(image, mirror_board.cols, mirror_board.rows, effort);
  if (!raw.mirror_board_px) {
    raw.transducer_board_px = FindBoardCorners(image, transducer_board.cols, transducer_board.rows, effort);
    return raw;
  }
  ImageU8 masked = image;
  MaskCornerGrid(*raw.mirror_board_px, mirror_board.cols, mirror_board.rows, 1.5, 128, &masked);
  raw.transducer_board_px = FindBoardCorners(masked, transducer_board.cols, transducer_board.rows, effort);
  return raw;
}

}  // namespace calbench
