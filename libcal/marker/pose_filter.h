// The marker tracker's Kalman filter (Stoll, Ren, Dupont 2012, Section
// IV-A, eq. 37): a constant-velocity model of the marker pose with the
// 12-element state
//
//   zeta = [x, y, z, phi, psi, theta, x', y', z', phi', psi', theta'],
//
// primes being time derivatives (per second). x, y, z (mm) are the marker
// origin in the image frame; phi, psi (rad) the direction of the shaft axis
// z_A; theta (rad) the roll about the shaft, measured from frame A as the
// marker solve measures it (pose_solve.h). The orientation parameters:
//
//   z_A = (cos phi cos psi, cos phi sin psi, sin phi)   (image frame: x
//   lateral, y elevation, z depth),
//
// i.e. phi is the shaft's pitch towards depth and psi its yaw about the
// depth axis. (The marker-shape calibration's phi, atan2(d_z, d_y), is
// the same angle for a shaft in the y-z plane; MarkerTracker's
// ShaftLocation computes it.)
// These two, rather than three Euler angles of T_im_M, because the
// measurement gives them directly and independently: the shaft segmentation
// gives the axis (phi, psi), the marker solve gives the roll theta relative
// to frame A (which the axis and the volume's apex fix), so each measured
// parameter has its own noise (Table I) and the filter stays linear. Their
// singularity, phi = +-90 deg (the shaft along the beams), is outside what
// can be tracked: a marker is imaged from its side, and frame A's y_A (the
// plane through the axis and the apex) is undefined when the axis passes
// through the apex. psi and theta are angles on the circle (innovations and
// estimates are wrapped); phi is not.
//
// Each coordinate has its own constant-velocity model: F = [1 dt; 0 1], the
// process noise that of a white acceleration held over a frame,
// Q = sigma_a^2 [dt^4/4 dt^3/2; dt^3/2 dt^2], and the measurement is the six
// pose parameters (H = [I 0]).
//
// The innovation threshold: a measurement whose squared Mahalanobis
// distance nu^T S^-1 nu (S = H P H^T + R) exceeds the gate is not fused; the
// filter is re-initialised at it, and the update says so (a jump: the
// marker moved faster than the model allows, or the detection locked onto
// another set of ridges). Without a measurement the filter predicts only
// (coasts); after lost_after frames in a row without one the track is
// lost and the next measurement starts a new one.
#pragma once

#include <Eigen/Core>

#include <optional>

namespace calbench {

using Vector12d = Eigen::Matrix<double, 12, 1>;
using Matrix12d = Eigen::Matrix<double, 12, 12>;
using PoseVector = Eigen::Matrix<double, 6, 1>;  // x, y, z (mm), phi, psi, theta (rad)
using PoseMatrix = Eigen::Matrix<double, 6, 6>;

// Indices into PoseVector (and the first half of the state).
enum PoseIndex { kPoseX = 0, kPoseY = 1, kPoseZ = 2, kPosePhi = 3, kPosePsi = 4, kPoseTheta = 5 };

// z_A for pitch phi and yaw psi, and back (a unit vector; phi in
// [-pi/2, pi/2], psi in [-pi, pi)).
Eigen::Vector3d ShaftDirection(double phi, double psi);
void ShaftAngles(const Eigen::Vector3d& direction, double& phi, double& psi);

// a - b with psi and theta wrapped into [-pi, pi).
PoseVector PoseDifference(const PoseVector& a, const PoseVector& b);

struct PoseFilterOptions {
  // Measurement noise (1 sigma): the paper's water-tank tracking errors
  // (Table I: x 0.5, y 0.6, z 0.6 mm; theta 0.075, phi 0.015, psi
  // 0.012 rad), the accuracy a measurement of a well-imaged marker has.
  Eigen::Vector3d position_sigma_mm{0.5, 0.6, 0.6};
  double phi_sigma_rad = 0.015;
  double psi_sigma_rad = 0.012;
  double theta_sigma_rad = 0.075;
  // Process noise: the acceleration the model allows (1 sigma per frame).
  // Hand-held laparoscopic motion reaches 10 mm/s (the paper's [26]) and
  // the paper's robot ran trapezoidal profiles; 20 mm/s^2 lets the model
  // pick up that speed within about half a second without re-initialising.
  // Angles: a roll of one turn in ~3 s (2 rad/s) reached in a second; the
  // shaft's direction changes ten times more slowly (the trocar holds it).
  double acceleration_sigma_mm_s2 = 20;
  double phi_acceleration_sigma_rad_s2 = 0.2;
  double psi_acceleration_sigma_rad_s2 = 0.2;
  double theta_acceleration_sigma_rad_s2 = 2;
  // The velocity's uncertainty at (re-)initialisation: up to the speed at
  // which the paper's filter lost the marker (15 mm/s) and the roll rate
  // above.
  double initial_velocity_sigma_mm_s = 15;
  double initial_angular_rate_sigma_rad_s = 2;
  // Squared Mahalanobis distance beyond which a measurement is a jump:
  // chi^2 with 6 degrees of freedom exceeds 33.1 with probability 1e-5, so
  // Gaussian measurement noise re-initialises once per ~80 min at
  // 20 volumes/s, while a roll off by a ridge's worth or a position off by
  // 3 mm is far beyond it.
  double innovation_gate = 33.1;
  // Frames without a measurement before the track is lost (20 volumes/s:
  // a quarter second; the velocity extrapolates ~0.1 mm per frame at the
  // paper's speeds, so a longer coast would search a region the
  // segmentation's prediction no longer narrows).
  int lost_after = 5;
};

enum class FilterStatus {
  kInitialised,    // the first measurement (or the first after a loss) started the track
  kAccepted,       // the measurement passed the gate and was fused
  kReinitialised,  // the measurement failed the gate: a jump; the filter restarted at it
  kCoasted,        // no measurement: prediction only
  kLost,           // no measurement for lost_after frames (or never any): no track
};
const char* ToString(FilterStatus status);

struct FilterStep {
  FilterStatus status = FilterStatus::kLost;
  // nu^T S^-1 nu of the measurement against the prediction (NaN when there
  // was no prediction or no measurement).
  double mahalanobis2 = 0;
  // The filtered pose and its covariance (unset when lost).
  std::optional<PoseVector> pose;
  PoseMatrix covariance = PoseMatrix::Zero();
  PoseVector velocity = PoseVector::Zero();
  int frames_without_measurement = 0;
};

// The predicted measurement at a time and its covariance: where to search.
struct PosePrediction {
  PoseVector pose;
  PoseMatrix covariance;             // H P H^T: the state's uncertainty
  PoseMatrix innovation_covariance;  // + R: what a measurement will scatter by
  // The radius (mm) of the sphere about pose's position that holds the
  // next measured position with the gate's probability (sqrt(gate) x the
  // largest sigma of the position part of innovation_covariance).
  double position_radius_mm = 0;
};

class PoseFilter {
 public:
  // Throws std::invalid_argument for a non-positive sigma, gate or lost_after.
  explicit PoseFilter(const PoseFilterOptions& options = {});

  // Fuses a measurement taken at time_s (seconds, increasing). Throws
  // std::invalid_argument when time_s does not increase or z is not finite.
  FilterStep Update(double time_s, const PoseVector& z);
  // A frame at time_s without a measurement.
  FilterStep Coast(double time_s);

  // The prediction at time_s (> the last update's time); unset when there
  // is no track.
  std::optional<PosePrediction> Predict(double time_s) const;

  bool tracking() const { return tracking_; }
  const Vector12d& state() const { return x_; }
  const Matrix12d& covariance() const { return P_; }
  const PoseMatrix& measurement_covariance() const { return R_; }
  void Reset() { tracking_ = false; }

 private:
  void Start(double time_s, const PoseVector& z);
  void PredictInPlace(double time_s, Vector12d& x, Matrix12d& P) const;
  FilterStep Step(FilterStatus status, double mahalanobis2) const;

  PoseFilterOptions options_;
  PoseMatrix R_;
  Eigen::Matrix<double, 6, 1> acceleration_variance_;
  bool tracking_ = false;
  bool has_time_ = false;
  double time_ = 0;
  int missed_ = 0;
  Vector12d x_ = Vector12d::Zero();
  Matrix12d P_ = Matrix12d::Identity();
};

}  // namespace calbench
