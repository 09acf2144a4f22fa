// The needle paper's accuracy protocols, evaluated from their samples
// (whether recorded by a live run or read from a log):
//  - pivot: the needle rotated about its fixed tip. Two estimates: the
//    classic pivot calibration from full poses (the tip in the needle frame
//    and the pivot in the tracker frame, linear least squares), and the
//    paper's (the point nearest to every estimated needle axis). Both report
//    the RMS residual (mm) and are exact on noiseless data.
//  - stage-steps: the needle stepped laterally on a linear stage through
//    the ultrasound image plane; the estimated needle axis meets the image
//    plane (z = 0 of the image frame) at a point compared with the needle
//    point segmented in the B-mode image (error mean +- std, 0.94 +- 0.46 mm
//    in the paper, 26 points).
//  - grid: the tip placed in each hole of a 3-D-printed grid whose hole
//    positions come from the marker plane's (checkerboard) pose; RMS of the
//    tip errors (0.49 mm in the paper, 4 x 5 holes at 10 mm).
#pragma once

#include <Eigen/Core>

#include <span>
#include <vector>

#include "libcal/chain/robot_chain.h"  // ChainInputError
#include "libcal/chain/statistics.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench::chain {

inline constexpr int kMinPivotPoses = 5;
// The tilt (RMS angle of the needle axes about their mean) below which the
// pivot is not determined to better than millimetres by tracker noise.
inline constexpr double kMinPivotTiltRad = 0.035;  // 2 degrees

struct PivotResult {
  Eigen::Vector3d tip_in_tool = Eigen::Vector3d::Zero();       // pose method
  Eigen::Vector3d pivot_in_tracker = Eigen::Vector3d::Zero();  // pose method
  double rms = 0;                   // RMS |R_i tip + t_i - pivot|, mm
  std::vector<double> residuals;    // per pose, mm
  Eigen::Vector3d line_pivot = Eigen::Vector3d::Zero();  // the paper's: nearest to all axes
  double line_rms = 0;              // RMS distance of the axes to line_pivot, mm
  std::vector<double> line_residuals;
  double tilt_rms_rad = 0;          // RMS angle between the axes and their mean
};

// poses: T_tracker_needle, the needle's axis along its z. Throws
// ChainInputError for fewer than kMinPivotPoses poses and for rotation
// about one axis only (the tip's offset along it is undetermined).
PivotResult EvaluatePivot(std::span<const RigidTransform> T_tracker_needle);

struct StageStepSample {
  int index = 0;
  double stage_mm = 0;                                  // stage position
  Eigen::Vector3d needle_point = Eigen::Vector3d::Zero();  // a point of the estimated axis, image frame
  Eigen::Vector3d needle_direction = Eigen::Vector3d::UnitZ();
  Eigen::Vector2d segmented = Eigen::Vector2d::Zero();  // (x, y) in the image plane, mm
};

struct StageStepsResult {
  std::vector<Eigen::Vector2d> estimated;  // axis meets z = 0, per sample
  std::vector<double> errors;              // |estimated - segmented|, mm
  Summary error;                           // mean, std (the paper's figures), RMS, max, p95
};

// Throws ChainInputError for fewer than 3 samples or an axis (nearly)
// parallel to the image plane (it names the sample).
StageStepsResult EvaluateStageSteps(std::span<const StageStepSample> samples);

// The grid of holes in the marker plane's frame: hole (row, col) at
// origin + col * pitch * x + row * pitch * y.
struct GridLayout {
  int rows = 4, cols = 5;
  double pitch_mm = 10;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d hole(int row, int col) const {
    return origin + Eigen::Vector3d(col * pitch_mm, row * pitch_mm, 0);
  }
};

struct GridSample {
  int index = 0;
  int row = 0, col = 0;
  Eigen::Vector3d tip = Eigen::Vector3d::Zero();  // estimated tip, camera frame
};

struct GridResult {
  std::vector<Eigen::Vector3d> holes;   // camera frame, per sample
  std::vector<Eigen::Vector3d> errors;  // tip - hole, camera frame
  Summary error;                        // of |tip - hole|: RMS is the paper's figure
};

// Throws ChainInputError for a hole outside the layout or fewer than 3 samples.
GridResult EvaluateGrid(const RigidTransform& T_camera_plate, const GridLayout& layout,
                        std::span<const GridSample> samples);

}  // namespace calbench::chain
