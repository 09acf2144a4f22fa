// Automatic extraction of a marked needle's edge points from one camera
// image, after Najafi et al. 2015 ("Automatic feature extraction"): the
// points Q_i where the needle's centreline crosses the edges of its black
// markings, ordered from the tip, for the closed-form pose (needle_pose.h).
//
// Stages (each reported in NeedleExtraction::diagnostics):
//  1. An initial centreline: the previous frame's, else the strongest
//     straight lines of a Hough transform on Canny edges (opencv_api.h).
//  2. Random lines around it (slope and intercept perturbed); along each,
//     the pixel values are differentiated by Holoborodko's smooth
//     noise-robust differentiator (N = 9, smooth_differentiator.h) and the
//     peaks of |derivative| kept by height, neighbour threshold, distance
//     and prominence (MATLAB's findpeaks; the paper's Table 1 defaults).
//     A line is "on the needle" when the longest run of alternating signs
//     holds more than 75 % of its peaks; its peaks become candidate points.
//     Fewer than 10 % lines on the needle: the initial line was wrong, and
//     a wide random search over the whole image follows.
//  3. Single-linkage hierarchical clustering of the candidates with a
//     distance cutoff (15 px); clusters smaller than 25 % of the largest
//     are dropped.
//  4. Each cluster's centre from a second-order polynomial (the marking
//     edge is a curved arc across the needle), refitted without outliers;
//     the centreline is the line through the centres.
//  5. Fine tuning: lines parallel to the centreline across the needle's
//     middle, their derivative peaks near each edge, a weighted quadratic
//     through them evaluated on the centreline: Q_i.
//  6. Perspective checks: half widths affine along the centreline, equal
//     marking gaps (gap over the product of its edges' half widths is one
//     constant), the longest consecutive run kept; the tip in view (a
//     black-to-bare-looking step without a black band's other edge beyond
//     it that ends at the needle's silhouettes, or, that edge beyond the
//     image, without the band's body up to the border) told from the
//     marking edges and dropped; a side-on needle's tip side flagged as a
//     guess (diagnostics.tip_side_ambiguous).
// Every loop is bounded by the options, so the time is bounded on any
// image (a few ms when tracking); an image without a needle gives
// found = false with the reason, never an exception.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/camera/lens_model.h"

namespace calbench {

// The image line { point + t * direction }, |direction| = 1 (pixels).
struct ImageLine2 {
  Eigen::Vector2d point = Eigen::Vector2d::Zero();
  Eigen::Vector2d direction = Eigen::Vector2d::UnitX();
  double Distance(const Eigen::Vector2d& q) const;  // orthogonal
};

struct NeedleExtractionOptions {
  // ---- Peaks along a line (the paper's Table 1) ----
  // MATLAB minpeakdistance (px): "related to the length of the markings
  // in pixels" (the paper), so below the shortest marking gap in view; the
  // paper's Table 1 has 200 for its setup. Over the paper's poses (depth
  // 10-50 mm, 40-90 deg to the optical axis) with its camera (f = 1673 px)
  // the farthest gaps at 50 mm and 40-45 deg are ~110-120 px, and 200 loses
  // them (half the edges there); for another camera or range scale it to
  // f * spacing * sin(angle) / depth of the farthest marking seen.
  double min_peak_distance_px = 100;
  double min_peak_height = 5;         // |derivative|, grey levels per px
  double peak_threshold = 0.1;        // a peak exceeds both neighbours by this
  double min_peak_prominence = 5;     // over the higher of the two bases (findpeaks)
  int differentiator_length = 9;      // Holoborodko N
  // ---- On-the-needle lines ----
  double alternating_fraction = 0.75;  // longest alternating run / peaks, must exceed
  int min_peaks_per_line = 2;
  int num_random_lines = 64;
  double random_offset_px = 40;    // intercept perturbation: uniform +- this
  double random_angle_rad = 0.02;  // slope perturbation: uniform +- this
  double min_on_needle_fraction = 0.10;  // below: wide search
  int wide_search_lines = 600;           // random lines over the whole image
  // ---- Clustering ----
  double cluster_cutoff_px = 15;
  double min_cluster_fraction = 0.25;  // of the largest cluster
  int min_cluster_points = 4;
  // ---- Result ----
  int min_edge_points = 3;           // fewer: no needle (the pose needs 3)
  double max_centre_residual_px = 4;  // cluster centres off the centreline: outliers
  int fine_lines = 9;                 // parallel lines for the fine tuning
  double fine_half_width_fraction = 0.5;  // of the needle's half width in the image
  double fine_search_px = 12;        // around each cluster centre along the line
  // Consecutive gaps, each over the product of its edges' half widths (a
  // constant for equal spacings in perspective), must agree within this
  // factor; the longest agreeing run of edges is kept. Raise it for a
  // needle with unequal marking spacings (to their largest ratio x 1.5).
  double max_spacing_ratio = 1.5;
  // The needle: marking edges this far apart along it, this thick (the
  // simulated needle's and the tracker's defaults). A gap longer than the
  // needle seen side-on shows (gap / width <= spacing / diameter) is no
  // marking's.
  double marking_spacing_mm = 10;
  double needle_diameter_mm = 1.3;
  // A bare-to-black-looking step at the tip end without a black band's
  // other edge at the expected spacing, within this fraction of its
  // strength, is the needle's tip and is dropped.
  double tip_partner_fraction = 0.3;
  // ---- Initial line ----
  double canny_low = 40, canny_high = 120;
  int hough_downscale = 2;   // Canny + Hough on an image this much smaller
  int hough_candidates = 4;  // distinct strongest lines tried in turn
  // Image direction towards the needle's tip. Zero: the previous line's
  // direction (tip to hub) if there is one, else perspective: the tip is
  // the end where the edges are closer together (farther from the camera,
  // as with a transducer-mounted camera).
  Eigen::Vector2d tip_towards = Eigen::Vector2d::Zero();
  std::uint64_t seed = 1;  // random lines: deterministic per seed
};

// One marking edge point Q_i.
struct NeedleEdgePoint {
  Eigen::Vector2d pixel = Eigen::Vector2d::Zero();
  // Going from the tip, the needle turns dark here (bare-to-black).
  bool to_black = false;
  double strength = 0;  // mean |derivative| of its fine-tuning peaks
  int support = 0;      // candidate points in its cluster
  // The needle's half width in the image here, across the centreline: the
  // edge's extent to the silhouette (half-height points of its step).
  double half_width_px = 0;
};

// What each stage saw, for a report page and for tuning on real images.
struct NeedleExtractionDiagnostics {
  std::string initial_source;  // "previous", "hough", "wide" or "" (none)
  std::vector<ImageLine2> hough_lines;  // distinct strongest lines, full resolution
  int lines_tried = 0;
  int lines_on_needle = 0;
  bool wide_search = false;
  std::vector<Eigen::Vector2d> candidate_points;  // peaks of on-the-needle lines
  int clusters = 0;
  int clusters_kept = 0;
  std::vector<Eigen::Vector2d> cluster_centres;
  double centreline_rms_px = 0;  // cluster centres about the fitted centreline
  double needle_half_width_px = 0;
  std::string tip_rule;  // "hint", "previous", "perspective" or "tip in view"
  // tip_rule "perspective" with the half width changing by less than its
  // noise over the edges (a needle seen side-on): the tip's side, and so
  // the order of the Q_i and the needle's direction, is a guess; a hint
  // (tip_towards) or a previous frame's line decides it.
  bool tip_side_ambiguous = false;
  double spacing_constant = 0;  // gap / (half width product), 1 / px
  // The strongest black-band partner step found tipwards of the tipmost
  // black-to-bare edge, over its strength (0: not checked).
  double tip_partner_ratio = 0;
  bool tip_step_dropped = false;  // the tip in view, told from the edges
  Eigen::Vector2d tip_step = Eigen::Vector2d::Zero();  // where it was
  // Every initial line tried, in order: "<source>: found" or
  // "<source>: <why not>".
  std::vector<std::string> attempts;
};

struct NeedleExtraction {
  bool found = false;
  // found == false: why, in words (e.g. "3 lines of 664 on a needle", "2
  // marking edges, 3 needed").
  std::string no_needle_reason;
  std::vector<NeedleEdgePoint> edges;  // Q_i, ordered from the tip
  ImageLine2 centreline;                // direction from the tip towards the hub
  NeedleExtractionDiagnostics diagnostics;

  std::vector<Eigen::Vector2d> Points() const;  // the Q_i pixels, in order
};

// previous: the last frame's centreline (tracking); nullopt for a first
// frame. Images ImageSearchRefusal (opencv_api.h) refuses give found =
// false with that reason.
// The half width across its image line that a needle of radius_mm shows
// at the axis point axis_camera (direction: the axis' unit direction), as
// NeedleEdgePoint::half_width_px measures it: the silhouette generator's
// offset beside the axis point (perpendicular to the axis and to the line
// of sight) projected through the lens, its component across the image of
// the axis.
double NeedleHalfWidthPx(const LensModel& lens, const Eigen::Vector3d& axis_camera,
                         const Eigen::Vector3d& direction, double radius_mm);

NeedleExtraction ExtractNeedleFeatures(const ImageU8& image,
                                       const NeedleExtractionOptions& options = {},
                                       const std::optional<ImageLine2>& previous = std::nullopt);

}  // namespace calbench
