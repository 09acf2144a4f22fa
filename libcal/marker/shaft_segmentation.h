// Instrument shaft segmentation in a 3-D ultrasound volume, the first step
// of the marker tracker (Stoll, Ren, Dupont 2012, Section IV-A): it gives
// T_im^A of eq. (1), the intermediate frame A on the shaft.
//
//   1. Threshold: voxels brighter than a level are collected (every
//      stride-th voxel along each axis, inside the search region when a
//      prediction is given), then a seeded random subsample of at most
//      max_points of them is kept.
//   2. PCA on subregions: the points are binned into cubic cells; a cell's
//      principal axes give its eccentricity (lambda_2 / lambda_1 of the
//      scatter) and its alignment (the first axis).
//   3. Adjoining cells of high eccentricity and similar alignment (first
//      axes within max_alignment_deg, each cell's line passing near the
//      other's centroid) form groups; the group with the most points is the
//      shaft (with a prediction: the most points among those aligned with
//      it).
//   4. RANSAC (libcal/geometry/ransac.h, LineEstimator) drops outliers among
//      the group's points; PCA (FitLine) of every sampled point within the
//      band about it, repeated once on the band about the PCA line, is the
//      axis (cells at the tip or clipped at a corner are not eccentric but
//      hold shaft points); the last PCA is on every bright voxel in the
//      band (final_stride), which halves the axis's angular noise.
//      Last, beyond the paper: PCA only of the band's voxels whose mirror
//      image across the axis (along x_A, across the shaft as the probe sees
//      it) lies in the imaged region too (inside the box, a non-zero voxel:
//      outside the scanner's field of view the volume is 0), the band
//      re-collected about each pass's line (mirror_passes). The shaft's
//      echo is symmetric across the shaft, but the bright strip is wide
//      (the sleeve's speckle arc and the PSF's tails above the threshold:
//      ~5 mm), and where the box or the field of view cuts it obliquely (a
//      sheared end, or a side cut off along a stretch), PCA turned the axis
//      toward the longer side. Measured against the twin's truth on the
//      robot-chain bench's volumes (244 frames, 12 speckle seeds; the 80 x
//      48 x 96 voxel box, the shaft diagonal in it): before, across the
//      shaft -0.15 +- 0.22 mm at the marker and 46 +- 29 mrad of turn about
//      y_A, up to 1.3 mm / 0.12 rad where a side is cut; the same volumes
//      in a box and field of view that cut nothing: -0.04 +- 0.06 mm,
//      2 +- 5 mrad; with neither the ridges nor an isotropic PSF any
//      different (the ridges, the sleeve and the PSF's anisotropy are not
//      the cause). After: -0.03 +- 0.07 mm across, 3 +- 14 mrad about y_A
//      (vc-tools pool.py over the tracker's true errors).
//   5. Frame A (the paper's Fig. 2 inset), as calbench::ShaftFrameA
//      (libcal/ultrasound/volume.h) builds it: z_A along the axis, toward
//      the instrument tip; y_A in the plane of z_A and the volume's apex,
//      pointing from the axis toward the apex (the shaft surface facing the
//      probe is on the +y_A side); x_A = y_A x z_A; the origin r_imA where
//      the axis enters the box of voxel centres going along +z_A. The tip's
//      direction is, in this order: the prediction's (when tracking); the
//      caller's tip_direction (the side the instrument comes from is often
//      known); else the end of the shaft's bright extent that stops inside
//      the volume, while the other end runs to the boundary (the shaft
//      leaves the volume there), when the two ends' gaps to the boundary
//      differ by more than cell_size_mm; else z_A has a positive component
//      along the volume's x axis (and oriented_by says which rule held).
//
// Bad input is a named status, never an exception: a volume with too few
// bright voxels, or bright voxels that form no elongated group (no shaft
// in view). Run time is bounded: the scan touches each strided voxel once,
// cells and RANSAC see at most max_points points, the final PCA the voxels
// of the band.
//
// Millimetres, the image frame im of the volume (libcal/ultrasound/volume.h).
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "libcal/geometry/fit.h"
#include "libcal/geometry/rigid_transform.h"
#include "libcal/ultrasound/volume.h"

namespace calbench {

// Frame A in the image frame and the axis' length inside the volume.
struct ShaftFrame {
  RigidTransform T_im_A;       // maps points of A into im
  double length_in_volume = 0;  // from the origin along z_A to where the axis leaves the voxel box, mm

  Eigen::Vector3d origin() const { return T_im_A.translation(); }
  Eigen::Vector3d x_axis() const { return T_im_A.rotation().col(0); }
  Eigen::Vector3d y_axis() const { return T_im_A.rotation().col(1); }  // toward the apex
  Eigen::Vector3d z_axis() const { return T_im_A.rotation().col(2); }  // toward the tip
  // The point at s mm along z_A from the origin.
  Eigen::Vector3d AxisPoint(double s) const { return origin() + s * z_axis(); }
};

// Frame A (ShaftFrameA) for an axis line whose direction points toward the
// tip, with its length inside the volume. nullopt when the line misses the
// voxel box or passes through the apex.
std::optional<ShaftFrame> ShaftFrameFromAxis(const Volume& volume, const Line3& axis_toward_tip,
                                             const Eigen::Vector3d& apex);

enum class ShaftStatus {
  kOk,
  kInvalidVolume,       // the volume breaks Volume's invariants (CheckVolume's message)
  kTooFewBrightVoxels,  // fewer than min_bright_points above the threshold (in the search region)
  kNoShaft,             // bright voxels, but no elongated group of cells (speckle, a blob, clutter)
  kAxisOutsideVolume,   // the fitted axis does not cross the voxel box (degenerate volume)
};
const char* ShaftStatusName(ShaftStatus status);

// Which rule chose the direction of z_A (see above).
enum class AxisOrientation { kPrediction, kTipDirection, kExtent, kConvention };

// A predicted pose while tracking: the search is limited to the cylinder of
// radius radius_mm about the predicted axis (direction toward the tip).
struct ShaftSearchRegion {
  Line3 axis;
  double radius_mm = 6;
};

struct ShaftSegmentationOptions {
  float threshold = 120;  // grey level (0..255) of a bright voxel
  int stride = 2;         // scan every stride-th voxel along each axis
  // The final PCA takes every final_stride-th voxel in the band about the
  // RANSAC line (the twin: 0.2-0.4 deg with 1, 0.6-1.3 deg with 2).
  int final_stride = 1;
  // A shaft's bright strip fills a fraction of the band about its axis
  // (the twin: 0.14-0.18); above this the band is a bright region (kNoShaft).
  double max_band_fill = 0.6;
  int max_points = 2500;  // random subsample of the bright voxels
  int min_bright_points = 40;
  double cell_size_mm = 8;
  int min_cell_points = 12;
  // A cell is eccentric when lambda_2 / lambda_1 of its scatter is below
  // this (a line segment: 0; an isotropic blob: 1; a 3 mm shaft across an 8
  // mm cell: ~0.1).
  double max_eigen_ratio = 0.2;
  double max_alignment_deg = 15;   // first axes of adjoining cells
  double max_offset_mm = 3;        // a cell's centroid from its neighbour's line
  int min_shaft_points = 30;       // points in the chosen group
  // RANSAC's inlier band about the axis: the shaft's radius plus the PSF
  // plus PCA's offset toward the echoing top (a 3 mm shaft: 3 mm).
  double ransac_max_error_mm = 3;
  // PCA passes on the band's points whose mirror across the axis is in the
  // imaged region (step 4, last part; each re-collects the band about the
  // last line, so that the band's own cut is symmetric too; the twin
  // converges in 2-3); 0: the band's PCA as it is (the paper's).
  int mirror_passes = 3;
  Eigen::Vector3d apex = Eigen::Vector3d::Zero();  // the probe's apex in im (frame A's y_A)
  std::optional<Eigen::Vector3d> tip_direction;    // orients z_A when the extent cannot
  std::uint64_t seed = 0;
};

struct ShaftSegmentation {
  ShaftStatus status = ShaftStatus::kNoShaft;
  std::string reason;  // empty when ok; otherwise what was found and which option to look at
  bool ok() const { return status == ShaftStatus::kOk; }

  ShaftFrame frame;
  Line3 axis;  // the PCA line of the inliers, direction = frame.z_axis
  // The inliers' extent along z_A from the origin (mm): where the shaft is seen.
  double support_begin = 0;
  double support_end = 0;
  double rms_mm = 0;  // inliers' distance to the axis
  AxisOrientation oriented_by = AxisOrientation::kConvention;

  int bright_points = 0;   // strided voxels above the threshold
  int sampled_points = 0;  // after the random subsample
  int eccentric_cells = 0;
  int shaft_cells = 0;
  int inliers = 0;
  std::vector<Eigen::Vector3d> inlier_points;  // for a report
};

ShaftSegmentation SegmentShaft(const Volume& volume, const ShaftSegmentationOptions& options,
                               const ShaftSearchRegion* prediction = nullptr);

}  // namespace calbench
