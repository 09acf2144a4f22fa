// One frame's needle: edge points (extracted, or given) -> closed-form pose
// (optionally refined) -> the needle line in the camera, transducer and
// ultrasound-image frames and its intersection with the image plane; and
// the log lines (CSV, JSON lines) that record it.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "rigs/tracking/needle_calibration.h"
#include "libcal/needle/feature_extraction.h"
#include "libcal/needle/needle_pose.h"

namespace calbench::track_needle {

struct TrackOptions {
  NeedleMarkings markings;  // spacings grow to the points found (equal spacing)
  double spacing_mm = 10;
  bool refine = false;
  NeedleRefinementOptions refinement;
  // The edges are found on the needle's surface; the axis is this far
  // behind them (NeedleAxisFromNearGenerator). 0.65 mm: the paper's and the
  // simulated bench's 1.3 mm needle.
  double needle_radius_mm = 0.65;
  // The needle's half width the extraction measured at each edge over the
  // half width a needle of needle_radius_mm shows at the pose's point there
  // (NeedleHalfWidthPx) must lie in this range, else the points are not all
  // the needle's edges (clutter or a stroke on the background gives a pose
  // whose depth its widths contradict). Below 1: the measured extent stops
  // where the marking step fades (shading towards the limb, an edge curved
  // beyond the fine search): 0.70-1.00 over the paper's poses; above 1 by
  // the blur only. 0 switches the check off.
  double min_width_ratio = 0.55;
  double max_width_ratio = 1.45;
};

struct FrameResult {
  std::string frame;
  bool found = false;
  std::string reason;  // found == false: why (no needle, degenerate pose)
  std::vector<Eigen::Vector2d> edge_points_px;
  std::optional<ImageLine2> centreline;
  NeedlePose pose;
  NeedleLine camera, transducer;
  std::optional<NeedleLine> image;                 // ultrasound-image frame (mm)
  std::optional<Eigen::Vector3d> intersection_mm;  // with the image plane z = 0, image frame
  std::optional<Eigen::Vector2d> intersection_px;  // (u, v) pixels of the B-mode image
  // The extraction could not tell the tip's side (a needle seen side-on,
  // no hint, no previous frame, no tip in view): the line is right, but the
  // tip and the direction may be the other way round.
  bool tip_side_uncertain = false;
};

// The message for FrameResult::tip_side_uncertain: what to give.
inline constexpr const char* kTipSideUncertain =
    "tip side uncertain: the needle is seen side-on (its width does not change along it), so the tip and the "
    "direction may be reversed; give the image direction towards the tip (track-needle --tip-towards DX DY)";

// The pose from given edge points (ordered from the tip).
FrameResult TrackPoints(const std::string& frame, const std::vector<Eigen::Vector2d>& points,
                        const TrackerCalibration& calibration, const TrackOptions& options);

// Edge points from the extraction, then TrackPoints, then the width check
// (TrackOptions::min_width_ratio): an end edge whose width contradicts the
// pose is dropped while more than 3 remain; otherwise the frame is refused
// as "too few edges on the needle" (kTooFewEdges starts the reason).
inline constexpr const char* kTooFewEdges = "too few edges on the needle";
FrameResult TrackExtraction(const std::string& frame, const NeedleExtraction& extraction,
                            const TrackerCalibration& calibration, const TrackOptions& options);

// Edge points per frame from a CSV file: "frame,u,v" rows (a header line
// and '#' comments allowed), a frame's points in order from the tip; or
// "u,v" rows, all one frame named after the file. Throws
// std::runtime_error naming the file and line.
std::vector<std::pair<std::string, std::vector<Eigen::Vector2d>>> ReadPointsCsv(const std::string& path);

enum class LogFormat { kCsv, kJsonLines };
// .csv: CSV; .jsonl / .json / .ndjson: JSON lines; else std::invalid_argument.
LogFormat LogFormatFor(const std::string& path);

void WriteLogHeader(std::ostream& out, LogFormat format);
void WriteLogLine(std::ostream& out, LogFormat format, const FrameResult& result);
// The human line printed per frame.
std::string Summary(const FrameResult& result);

}  // namespace calbench::track_needle
