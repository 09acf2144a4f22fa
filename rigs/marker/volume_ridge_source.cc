#include "rigs/marker/volume_ridge_source.h"

#include <cmath>
#include <algorithm>
#include <limits>
#include <numbers>
#include <utility>

#include "rigs/marker/shaft_placement.h"

namespace calbench::rigs {

VolumeRidgeSourceConfig DefaultVolumeRidgeSourceConfig(VolumeProbe probe, const MarkerTwin& twin) {
  VolumeRidgeSourceConfig c{.probe = std::move(probe), .instrument = MarkedInstrument{twin.TrueShape()}};
  c.detection.min_height_mm = 0.15;
  c.detection.surface_radius_mm = 1.7;
  return c;
}

VolumeRidgeSource::VolumeRidgeSource(std::string name, std::shared_ptr<const MarkerTwin> twin,
                                     VolumeRidgeSourceConfig config)
    : RidgeSource(std::move(name)), twin_(std::move(twin)), config_(std::move(config)), solver_(twin_->design()) {
  for (int n : config_.roi_voxels) {
    if (n < 8 || n > 512) throw DeviceError(this->name(), "the volume box must be 8..512 voxels along each axis");
  }
  if (!(config_.stated_ridge_noise_mm >= 0)) throw DeviceError(this->name(), "the stated ridge noise must be >= 0");
  config_.instrument.shape = twin_->TrueShape();
  config_.segmentation.apex = config_.probe.apex_im;
  // The middle of the ridges' range along the shaft (the design's, over the
  // turn): the box is centred there, not on l = 0, which may be at one end.
  double lo = 1e300, hi = -1e300;
  mean_ridges_ = Eigen::VectorXd::Zero(twin_->design().ridges());
  for (int k = 0; k < 64; ++k) {
    const Eigen::VectorXd f = twin_->design().Value(2 * std::numbers::pi * k / 64);
    lo = std::min(lo, f.minCoeff()), hi = std::max(hi, f.maxCoeff());
    mean_ridges_ += f / 64;
  }
  marker_middle_ = 0.5 * (lo + hi);
}

VolumeRidgeSource::~VolumeRidgeSource() = default;

Eigen::Vector3d VolumeRidgeSource::ShaftDirection(const MarkerLocation& where) {
  return ShaftPlacement{}.ImageShaft(where).rotation().col(2);
}

RigidTransform VolumeRidgeSource::MarkerPoseAt(const VolumeTwin& twin, const MarkerLocation& where, double theta,
                                               double t) {
  const Eigen::Vector3d u = ShaftDirection(where);
  return twin.MarkerPose(Eigen::Vector3d(where.x, 0, where.z) + t * u, u, theta);
}

// The probe's grid cut to the box about the location (one twin per
// location: the robot stays there while the marker turns).
const VolumeTwin& VolumeRidgeSource::TwinAt(const MarkerLocation& where) {
  if (volume_twin_ && twin_where_ && twin_where_->x == where.x && twin_where_->z == where.z &&
      twin_where_->phi == where.phi) {
    return *volume_twin_;
  }
  VolumeProbe probe = config_.probe;
  probe.size = config_.roi_voxels;
  const Eigen::Vector3d centre = Eigen::Vector3d(where.x, 0, where.z) + marker_middle_ * ShaftDirection(where);
  for (int a = 0; a < 3; ++a) probe.origin_im[a] = centre[a] - 0.5 * (probe.size[std::size_t(a)] - 1) * probe.spacing[a];
  volume_twin_ = std::make_unique<VolumeTwin>(std::move(probe), config_.instrument, config_.scan);
  twin_where_ = where;
  return *volume_twin_;
}

// From frame A's origin along z_A to where the axis crosses y = 0 (the
// location's shafts are never parallel to it: phi < 90 deg).
double VolumeRidgeSource::CrossingOfPlaneY0(const ShaftFrame& frame) {
  const Eigen::Vector3d origin = frame.origin(), z = frame.z_axis();
  return std::abs(z.y()) < 1e-9 ? 0.0 : -origin.y() / z.y();
}

SimulatedVolume VolumeRidgeSource::Render(const MarkerLocation& where, double true_theta, double true_t,
                                          uint64_t key) {
  require_active("observe the marker's ridges");
  const VolumeTwin& twin = TwinAt(where);
  return twin.Render(MarkerPoseAt(twin, where, true_theta, true_t), key);
}

RidgeObservation VolumeRidgeSource::Observe(const MarkerLocation& where, double true_theta, double true_t,
                                            uint64_t key) {
  const int n = twin_->design().ridges();
  RidgeObservation o{Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN())};
  const SimulatedVolume v = Render(where, true_theta, true_t, key);

  ShaftSegmentationOptions segmentation = config_.segmentation;
  segmentation.tip_direction = ShaftDirection(where);
  segmentation.seed = key;
  const ShaftSegmentation shaft = SegmentShaft(v.volume, segmentation);
  if (!shaft.ok()) return o;
  // The bench's prior: the robot put the marker's reference point on y = 0,
  // so ridge i is near its mean position over the turn from there (the
  // marker's unknown offset on the shaft is a mm or two): it tells the
  // true combination from one a ridge spacing off, which the shape alone
  // cannot (an n = 3 marker allows it).
  RidgePrediction prior{mean_ridges_.array() + CrossingOfPlaneY0(shaft.frame), config_.prior_sigma_mm,
                        config_.prior_margin_mm};
  const RidgeDetection ridges = DetectRidges(v.volume, shaft.frame, solver_, config_.detection, &prior);
  if (!ridges.ok() || !(ridges.pose.residual <= config_.max_residual_mm)) return o;
  o.l = ridges.l.array() - CrossingOfPlaneY0(ridges.frame);
  return o;
}

}  // namespace calbench::rigs
