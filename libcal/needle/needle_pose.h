// The needle's pose from the edges of its markings, seen by one calibrated
// camera: the closed form of Najafi et al. 2015 (eqs. 1-21), an optional
// reprojection refinement with covariance, and the tip.
//
// Inputs: p >= 3 image points Q_1..Q_p (px), the intersections of the
// needle's centreline with the marking edges, ordered along the needle
// starting with the edge nearest the tip; the known distances d_i =
// |P_{i+1} - P_i| between consecutive edges (mm, equal or not); the camera's
// lens model (mrcal), through which the points are unprojected to unit rays
// V_i (eq. 2, so lens distortion is undone exactly, not approximated).
//
// Closed form: the rays span the plane through the camera centre and the
// needle; A = V_1 and B = n x A (eqs. 7-10) give each ray's coordinates
// (alpha_i, beta_i). Every pair of segments (i, j) must have the same unit
// direction (eq. 5), which is linear in the depths S = (s_1..s_p): rows
// (14) and (15) of C S = 0 (eqs. 16-19). S is C's null vector (the right
// singular vector of the smallest singular value), scaled by the spacings
// (eq. 21, in the least-squares form over all segments so that noise on one
// segment is averaged, identical to eq. 21 without noise). P_i = s_i V_i
// (eq. 3, camera centre F at the origin).
//
// Frames: camera optical frame (x right, y down, z forward), mm.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// Why a pose cannot be computed. Each is a property of the input, so a
// caller can tell the user what to change.
enum class NeedlePoseFailure {
  kTooFewPoints,        // fewer than 3 edge points
  kSpacingMismatch,     // spacings.size() != points - 1, or a spacing <= 0
  kUnprojectable,       // a point the lens model cannot unproject
  kNotCollinear,        // the rays do not lie in one plane through the camera
                        // centre (points not on one image line beyond the threshold)
  kAlongRay,            // the needle points (nearly) at the camera centre:
                        // its rays coincide, the plane is undefined
  kDegenerateSystem,    // C S = 0 has no unique solution (null space not 1-d)
  kBehindCamera,        // the solution puts points behind the camera
};

// "too-few-points", "spacing-mismatch", "unprojectable", "not-collinear",
// "along-ray", "degenerate-system", "behind-camera".
std::string_view ToString(NeedlePoseFailure failure);

class NeedlePoseError : public std::runtime_error {
 public:
  NeedlePoseError(NeedlePoseFailure failure, const std::string& message)
      : std::runtime_error(message), failure_(failure) {}
  NeedlePoseFailure failure() const { return failure_; }

 private:
  NeedlePoseFailure failure_;
};

// The needle's markings, as its data sheet gives them.
struct NeedleMarkings {
  // d_i between consecutive marking edges, in the order of the points (mm).
  std::vector<double> spacings_mm;
  // Distance from the tip to the first marking edge along the needle (mm).
  double tip_to_first_edge_mm = 0;

  // p - 1 equal spacings.
  static NeedleMarkings Equal(int num_points, double spacing_mm, double tip_to_first_edge_mm);
  // Cumulative distance of each edge from the first (0, d_1, d_1 + d_2, ...).
  std::vector<double> EdgeOffsets() const;
};

struct NeedlePoseOptions {
  // Largest angle (rad) between a ray and the plane of all rays: a point
  // farther than this from the image line of the others is not on the
  // needle. 6e-3 rad is ~10 px at a 1650 px focal length: four times the
  // paper's 2.5 px edge noise, so noisy edges pass and a stray edge does not.
  double max_off_plane_rad = 6e-3;
  // Smallest angle (rad) spanned by the rays: below it the needle points at
  // the camera (kAlongRay). 1e-3 rad ~ 1.6 px between first and last edge.
  double min_ray_spread_rad = 1e-3;
  // Smallest ratio of C's second-smallest to largest singular value below
  // which the null space is taken as not 1-d (kDegenerateSystem).
  double min_singular_ratio = 1e-9;
};

// A 3-D line: a point and a unit direction.
struct NeedleLine {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitZ();

  NeedleLine Transformed(const RigidTransform& T_a_b) const {
    return {T_a_b * point, T_a_b.rotation() * direction};
  }
  // The point where the line meets the plane z = 0 of the frame the line is
  // in; nullopt if the line is parallel to it (|direction.z| < 1e-12).
  std::optional<Eigen::Vector3d> IntersectZPlane() const;
};

struct NeedlePose {
  std::vector<Eigen::Vector3d> rays;            // V_i, unit, camera frame
  std::vector<Eigen::Vector3d> points_camera;   // P_i, mm
  Eigen::Vector3d direction_camera = Eigen::Vector3d::UnitX();  // unit, P_1 -> P_p (eq. 6's U)
  Eigen::Vector3d tip_camera = Eigen::Vector3d::Zero();  // P_1 - tip_to_first_edge * U
  double reprojection_rms_px = 0;               // of the points below, vs Q_i
  bool refined = false;
  // After RefineNeedlePose: covariance (mm^2, rad^2-like) of (P_1, U) as a
  // 6x6 block matrix [P_1; U] in the camera frame, from the Gauss-Newton
  // normal equations scaled by the given pixel sigma. U's block is singular
  // along U (unit-norm constraint).
  std::optional<Matrix6d> covariance;

  NeedleLine Line() const { return {points_camera.front(), direction_camera}; }
};

// The closed form from unit rays V_i (camera frame) and spacings: the core
// of SolveNeedlePose, for callers that already have rays (the sensitivity
// study's pinhole). points_camera only; no reprojection error. Throws
// NeedlePoseError.
NeedlePose SolveNeedlePoseFromRays(std::span<const Eigen::Vector3d> rays, const NeedleMarkings& markings,
                                   const NeedlePoseOptions& options = {});

// Unprojects edge_points_px through lens (eq. 2) and solves the closed form;
// fills the tip and the reprojection RMS. Throws NeedlePoseError.
NeedlePose SolveNeedlePose(const LensModel& lens, std::span<const Eigen::Vector2d> edge_points_px,
                           const NeedleMarkings& markings, const NeedlePoseOptions& options = {});

struct NeedleRefinementOptions {
  double edge_sigma_px = 2.5;  // the edge points' noise, for the covariance
  int max_iterations = 50;
};

// Minimises the reprojection error sum |project(P_1 + c_i U) - Q_i|^2 over
// (P_1, U) with |U| = 1 (c_i = EdgeOffsets), starting at initial (Ceres),
// and fills the covariance. Throws NeedlePoseError (kBehindCamera) if the
// solver cannot keep the points in front of the camera.
NeedlePose RefineNeedlePose(const LensModel& lens, std::span<const Eigen::Vector2d> edge_points_px,
                            const NeedleMarkings& markings, const NeedlePose& initial,
                            const NeedleRefinementOptions& options = {});

// The needle's axis from a pose solved on its surface. A marking edge is a
// circle around the axis; where the image centreline crosses it is the
// projection of the circle's point on the generator nearest the camera: the
// plane through the camera centre and the axis contains that generator, and
// projects to the axis' image line. So the points found lie on that
// generator (collinear, same spacings), and the closed form and the
// refinement return it; the axis is radius_mm further, perpendicular to the
// needle and away from the camera centre. Shifts the points and the tip
// (the needle's direction and the covariance are unchanged). Without it the
// line is off by the radius (0.65 mm for a 1.3 mm needle), and its point
// along the needle by up to r / tan(angle between needle and view ray).
NeedlePose NeedleAxisFromNearGenerator(const NeedlePose& surface_pose, double radius_mm);

}  // namespace calbench
