#include "libcal/camera/detection.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "libcal/camera/apriltag_api.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/camera/saddle_refinement.h"
#include "libcal/camera/tag_corners.h"

namespace calbench {

int BoardDetection::NumValid() const {
  return int(std::count_if(weights.begin(), weights.end(), [](double w) { return w > 0; }));
}

std::vector<Eigen::Vector3d> TargetPoints(const ChessboardSpec& board) {
  std::vector<Eigen::Vector3d> out;
  out.reserve(std::size_t(board.cols * board.rows));
  for (int r = 0; r < board.rows; ++r)
    for (int c = 0; c < board.cols; ++c) out.emplace_back(c * board.spacing_mm, r * board.spacing_mm, 0);
  return out;
}

std::vector<Eigen::Vector3d> TargetPoints(const AprilGridSpec& grid) {
  const double s = grid.tag_size_mm;
  const double pitch = s * (1 + grid.spacing_ratio);
  std::vector<Eigen::Vector3d> out;
  out.reserve(std::size_t(grid.NumCorners()));
  for (int t = 0; t < grid.tags_x * grid.tags_y; ++t) {
    const double x0 = (t % grid.tags_x) * pitch;
    const double y0 = (t / grid.tags_x) * pitch;
    // Kalibr's corner order: bottom-left, bottom-right, top-right, top-left
    // (y up).
    out.emplace_back(x0, y0, 0);
    out.emplace_back(x0 + s, y0, 0);
    out.emplace_back(x0 + s, y0 + s, 0);
    out.emplace_back(x0, y0 + s, 0);
  }
  return out;
}

ChessboardOutcome DetectChessboardReported(const ImageU8& image, const ChessboardSpec& board,
                                           const ChessboardDetectOptions& options) {
  // OpenCV locates and labels the corners; the symmetric refinement makes
  // them accurate (~0.01 px on the ray-traced twin, where OpenCV's own
  // sub-pixel corners are off by 0.04-0.18 px RMS on tilted boards).
  const auto t0 = std::chrono::steady_clock::now();
  const auto elapsed = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  ChessboardSearchOptions search;
  search.budget_s = options.budget_s;
  search.quick_first = options.quick_locator;
  ChessboardSearch found = SearchChessboard(image, board.cols, board.rows, search);
  ChessboardOutcome out;
  out.budget_exceeded = found.budget_exceeded;
  out.refusal = found.refusal;
  out.seconds = found.seconds;
  if (!found.corners) return out;
  try {
    RefineChessboardSaddles(image, board.cols, board.rows, &*found.corners);
  } catch (const OpenCvError& e) {
    out.refusal = std::string("corner refinement failed (") + e.what() + ")";
    return out;
  }
  BoardDetection d;
  d.imager = {image.width, image.height};
  d.pixels = std::move(*found.corners);
  d.weights.assign(d.pixels.size(), 1.0);
  out.detection = std::move(d);
  out.seconds = elapsed();
  return out;
}

std::string ChessboardOutcome::Describe(const ChessboardDetectOptions& options) const {
  if (!refusal.empty()) return refusal;
  if (detection) return "board found";
  if (budget_exceeded) {
    char budget[32];
    std::snprintf(budget, sizeof budget, "%g", options.budget_s);
    return std::string("detection budget of ") + budget + " s exceeded, board not found";
  }
  return "board NOT FOUND";
}

std::optional<BoardDetection> DetectChessboard(const ImageU8& image, const ChessboardSpec& board,
                                              const ChessboardDetectOptions& options) {
  return DetectChessboardReported(image, board, options).detection;
}

namespace {

double ShortestEdge(const std::array<Eigen::Vector2d, 4>& c) {
  double e = 1e300;
  for (std::size_t k = 0; k < 4; ++k) e = std::min(e, (c[k] - c[(k + 1) % 4]).norm());
  return e;
}

// A tag running off the image still decodes, but its quad is fitted to the
// cut border: its corners are off by pixels.
bool NearBorder(const std::array<Eigen::Vector2d, 4>& c, const ImageU8& image, double margin) {
  for (const auto& p : c) {
    if (p.x() < margin || p.y() < margin || p.x() > image.width - 1 - margin ||
        p.y() > image.height - 1 - margin) {
      return true;
    }
  }
  return false;
}

// The white gap outside a tag is the grid's spacing (the grid's margin is
// at least as wide).
TagCornerOptions EdgeOptions(const AprilGridSpec& grid) {
  TagCornerOptions o;
  o.gap_fraction = grid.spacing_ratio;
  return o;
}

}  // namespace

std::optional<BoardDetection> DetectAprilGrid(const ImageU8& image, const AprilGridSpec& grid,
                                             const AprilGridDetectOptions& options) {
  const int num_tags = grid.tags_x * grid.tags_y;
  BoardDetection d;
  d.imager = {image.width, image.height};
  d.pixels.assign(std::size_t(grid.NumCorners()), Eigen::Vector2d::Zero());
  d.weights.assign(d.pixels.size(), 0.0);
  bool any = false;
  AprilTagOptions tag_options;
  tag_options.quad_decimate = options.quad_decimate;
  for (const AprilTagDetection& tag : DetectTag36h11(image, tag_options)) {
    const int t = tag.id - grid.first_id;
    if (t < 0 || t >= num_tags) continue;  // another target's tag
    const double edge = ShortestEdge(tag.corners);
    if (NearBorder(tag.corners, image, 3.0)) continue;  // border cut by the image edge
    // A window of ~1/6 of the tag edge stays inside the tag's black border
    // and the neighbouring corner square, which are each >= 1/8 of the edge.
    const int half_window = std::clamp(int(edge / 6), 2, 8);
    std::vector<Eigen::Vector2d> refined(tag.corners.begin(), tag.corners.end());
    if (options.subpixel_saddles) {
      RefineCorners(image, half_window, &refined);
    } else if (options.refine_edges) {
      const std::optional<RefinedTagCorners> r = RefineTagCorners(image, tag.corners, EdgeOptions(grid));
      if (!r) continue;  // a doubtful corner is worse than none
      refined.assign(r->corners.begin(), r->corners.end());
    }
    bool ok = true;
    for (std::size_t k = 0; k < 4; ++k) ok = ok && (refined[k] - tag.corners[k]).norm() < edge / 4;
    if (!ok) continue;
    for (std::size_t k = 0; k < 4; ++k) {
      d.pixels[std::size_t(4 * t) + k] = refined[k];
      d.weights[std::size_t(4 * t) + k] = 1.0;
    }
    any = true;
  }
  if (!any) return std::nullopt;
  return d;
}

}  // namespace calbench
