// The closed kinematic chain of the marker paper's robot evaluation
// (Stoll, Ren, Dupont 2012, section V-C, eqs. 39-41, Table I).
//
// Frames: robot base R, robot wrist W, ultrasound image im, marker body M.
// The robot's encoders give T_R_W(i); the tracker gives T_im_M(i) (the
// paper's T_A^im T_M^A); the mount T_W_M and the probe's place T_R_im are
// constant. Eq. 39: T_R_M = T_R_W T_W_M. Eq. 41, the chain error:
//
//   E_i = T_M_R(i) T_R_im T_im_M(i) = (T_R_W(i) T_W_M)^-1 T_R_im T_im_M(i)
//
// (identity when robot and tracker agree). Two solvers estimate the
// constant transforms:
//  - the paper's two-step method (SolveTwoStep): T_R_im by a batch least
//    squares fit of the position components of E, i.e. the rigid
//    registration of the tracked marker origins to the robot's (Umeyama);
//    then the marker's roll about its shaft axis z_M in T_W_M refined so
//    that the theta error has zero mean. T_W_M is otherwise the nominal
//    (mount drawing, caliper) value and is trusted as such.
//  - the joint robot-world/hand-eye solve (SolveJoint): A_i X = Z B_i with
//    A_i = T_R_W(i), X = T_W_M, Z = T_R_im, B_i = T_im_M(i): seeded by
//    OpenCV's calibrateRobotWorldHandEye (Shah), refined with Ceres on the
//    whitened 6-vector of E_i (robust Huber loss), with the covariance of
//    both transforms: by the delete-one-pose jackknife over the fit's
//    poses (repeated visits of one commanded pose are one unit) when there
//    are enough of them, else the Gauss-Newton covariance of the fit.
//    The jackknife is the covariance the tracker's errors call for: they
//    differ from pose to pose in size (heteroscedastic), are heavy-tailed
//    (a ridge one voxel off), and repeat at a revisited pose (the speckle
//    moves with the instrument), none of which the Gauss-Newton covariance,
//    whitened by one per-component sigma, can see.
// Samples flagged as jumps by the tracker's innovation filter are excluded
// from both, as in the paper.
#pragma once

#include <Eigen/Core>

#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/geometry/transform_covariance.h"

namespace calbench::chain {

// Input the chain cannot be evaluated from (too few poses, degenerate
// motion); what() says what is missing and what to do.
class ChainInputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RobotChainSample {
  int index = 0;  // sample number (as logged)
  double time_s = 0;
  RigidTransform T_robot_wrist;   // encoders, nominal kinematics
  RigidTransform T_image_marker;  // tracker output
  bool jump = false;              // the innovation filter flagged a jump
  int visit = -1;                 // >= 0: repeated visit of commanded pose `visit` (ISO 9283)
};

// The fewest usable (non-jump) samples: the registration needs 3
// non-collinear points, AX = ZB at least 3 pose pairs; 6 leaves the fit
// some redundancy and is what we ask for.
inline constexpr int kMinChainSamples = 6;

struct ChainSolution {
  std::string method;  // "two-step (paper)" or "joint AX=ZB"
  RigidTransform T_robot_image;   // T_im^R in the paper's notation
  RigidTransform T_wrist_marker;  // T_M^W
  // Joint solve only: left twist of T_robot_image, right twist of
  // T_wrist_marker (transform_covariance.h), and their 6x6 cross term.
  std::optional<TransformCovariance> cov_robot_image, cov_wrist_marker;
  std::vector<int> used;               // sample indices the fit used
  std::vector<int> excluded_jumps;     // flagged by the innovation filter
  std::vector<int> rejected_outliers;  // rejected by the joint solve's outlier test
  // Joint solve: the per-component noise it estimated for E ([omega; t],
  // marker frame; rad, mm), used to whiten its residuals.
  Eigen::Matrix<double, 6, 1> residual_sigma = Eigen::Matrix<double, 6, 1>::Zero();
  // Joint solve: how the covariance was found ("jackknife", "gauss-newton"
  // or empty without one) and from how many independent units (poses, a
  // repeated visit's cycles as one; at most 40 contiguous groups of them).
  std::string covariance_method;
  int covariance_units = 0;
};

// The fewest independent poses for the jackknife covariance: the 12 x 12
// covariance of (X, Z) has at most units - 1 degrees of freedom, so 13
// keeps it of full rank; below, the Gauss-Newton covariance is reported.
inline constexpr int kMinJackknifePoses = 13;

// The paper's method. T_wrist_marker_nominal: the mount's drawing value.
ChainSolution SolveTwoStep(std::span<const RobotChainSample> samples,
                           const RigidTransform& T_wrist_marker_nominal);

struct JointSolveOptions {
  bool covariance = true;
  // Huber threshold on the whitened norm of E_i (sqrt of the chi-square
  // 6-dof 99 % quantile: inliers keep their full weight), and the outlier
  // test after the fit: squared whitened norm above the 99.9 % quantile.
  double huber = 4.1;
  double outlier_chi2 = 22.46;
  // false: the Gauss-Newton covariance even with enough poses for the
  // jackknife (cheaper; right only for independent Gaussian residuals).
  bool jackknife = true;
};

// The squared Mahalanobis distance within which an error of either of the
// solution's transforms lies with the 3-sigma probability (99.73 %), for
// the way its covariance was found: chi-square (6 dof) for the Gauss-Newton
// covariance; Hotelling's T^2 for the jackknife's, which was estimated from
// covariance_units poses (units - 1 dof: 52.5 for 19 poses, 36.7 for 27,
// tending to the chi-square's 20.06 as the poses grow).
double ThreeSigmaSquaredMahalanobis(const ChainSolution& solution);

// The joint AX = ZB solve. Throws ChainInputError for too few samples and
// for motion without rotation about two axes (the message names the axis
// that is missing, in the wrist frame).
ChainSolution SolveJoint(std::span<const RobotChainSample> samples,
                         const JointSolveOptions& options = {});

// Throws ChainInputError unless the wrist rotates, between the samples,
// about at least two distinct axes by kMinRotationSpreadRad (RMS) each.
inline constexpr double kMinRotationSpreadRad = 0.035;  // 2 degrees
void CheckRotationDiversity(std::span<const RobotChainSample> samples);

// The chain error of one sample.
struct SampleError {
  int index = 0;
  // Tracked minus robot marker origin, image frame: T_im_M.t - T_im_R T_R_M.t (mm).
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  // E's rotation vector in the marker frame: theta about the shaft axis
  // z_M (roll), phi about x_M, psi about y_M (rad).
  double theta = 0, phi = 0, psi = 0;
};

// A tracker's per-sample position errors (image frame) split into what a
// chain fit absorbs and what it can see: the least-squares c_im + R_i c_M,
// a constant offset in the image frame (which any fit takes into T_im^R)
// and one in the marker frame (into T_W^M: the marker's place on its shaft,
// for one), and the rest. R_image_marker[i] is the marker's true rotation
// in the image at sample i. On a twin, `rest` is the known error Table I
// measures.
struct ConstantOffsets {
  Eigen::Vector3d image = Eigen::Vector3d::Zero(), marker = Eigen::Vector3d::Zero();
  std::vector<Eigen::Vector3d> rest;
};
ConstantOffsets SplitConstantOffsets(std::span<const Eigen::Vector3d> errors_image,
                                     std::span<const Eigen::Matrix3d> R_image_marker);

std::vector<SampleError> ChainErrors(std::span<const RobotChainSample> samples,
                                     const ChainSolution& solution, bool include_jumps = false);

// Table I of the paper (mean position error, std x, y, z, std theta, phi,
// psi), plus ASTM F2554-style summary statistics of the position error
// magnitude (RMS, max, 95th percentile) and the means (biases).
struct ChainTable {
  int count = 0;
  double mean_position_error = 0;  // mean |position|
  Eigen::Vector3d std_position = Eigen::Vector3d::Zero();  // sample std of x, y, z
  Eigen::Vector3d mean_position = Eigen::Vector3d::Zero();
  double std_theta = 0, std_phi = 0, std_psi = 0;
  double mean_theta = 0, mean_phi = 0, mean_psi = 0;
  double rms_position_error = 0, max_position_error = 0, p95_position_error = 0;
  double rms_angle_error = 0, max_angle_error = 0;  // |(theta, phi, psi)|
};
ChainTable TabulateChainErrors(std::span<const SampleError> errors);

// k-fold held-out validation of the joint solve: samples dealt into k folds
// by order (sample i to fold i mod k, so every fold spans the trajectory);
// each fold's errors under the solution fitted to the other folds.
struct FoldResult {
  int fold = 0;
  int train = 0, test = 0;
  double rms_position_error = 0;  // held-out, mm
  double rms_angle_error = 0;     // held-out, rad
};
struct CrossValidation {
  int folds = 0;
  std::vector<FoldResult> results;
  double rms_position_error = 0;  // over every held-out sample
  double rms_angle_error = 0;
};
CrossValidation CrossValidateJoint(std::span<const RobotChainSample> samples, int folds);

// ISO 9283:1998 pose accuracy (AP, clause 7.2.1) and pose repeatability
// (RP, 7.2.2) from repeated visits of commanded poses: the attained pose is
// the tracker's, carried into the robot frame by the solution; the
// commanded pose is the robot's own (encoders, nominal kinematics, T_W_M).
// Orientation deviations a, b, c are the rotation vector of R_c^T R_j about
// the commanded pose's x, y, z. The tracker's noise is part of the figures
// (ISO 9283 asks for a measuring system well below the robot's RP).
struct PoseFigures {
  int visit = 0;
  int cycles = 0;
  double AP_p = 0;                     // mm
  Eigen::Vector3d AP_xyz = Eigen::Vector3d::Zero();  // mean attained - commanded, mm
  Eigen::Vector3d AP_abc = Eigen::Vector3d::Zero();  // |mean a|, |mean b|, |mean c|, rad
  double RP_l = 0;                     // l_bar + 3 S_l, mm
  Eigen::Vector3d RP_abc = Eigen::Vector3d::Zero();  // 3 S_a, 3 S_b, 3 S_c, rad (+-)
};
// Visits with fewer than 2 cycles are skipped; ISO 9283 asks for 30.
inline constexpr int kIso9283Cycles = 30;
std::vector<PoseFigures> EvaluateIso9283(std::span<const RobotChainSample> samples,
                                         const ChainSolution& solution);

// Orientation of T relative to a reference rotation, for the paper's Figs.
// 20-21: the rotation vector of R_ref^T R_T as (theta about z, phi about x,
// psi about y) of the reference frame (rad).
Eigen::Vector3d RelativeAngles(const Eigen::Matrix3d& R_ref, const Eigen::Matrix3d& R);

}  // namespace calbench::chain
