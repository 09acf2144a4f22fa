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

void VolumeRidgeSource::on_activate() {
  // A turn interrupted by a failure is recorded again from its start.
  turn_where_.reset();
  turn_volumes_.clear();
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
  const SimulatedVolume v = Render(where, true_theta, true_t, key);
  const bool same_turn = turn_where_ && turn_where_->x == where.x && turn_where_->z == where.z &&
                         turn_where_->phi == where.phi;
  if (!same_turn) {
    turn_where_ = where;
    turn_key_ = key;
    turn_volumes_.clear();
    turn_grid_ = Volume{v.volume.size, v.volume.spacing, v.volume.origin, {}};
  }
  std::vector<uint8_t> grey(v.volume.data.size());
  std::transform(v.volume.data.begin(), v.volume.data.end(), grey.begin(),
                 [](float g) { return static_cast<uint8_t>(std::clamp(g, 0.0f, 255.0f) + 0.5f); });
  turn_volumes_.push_back(std::move(grey));
  return {Eigen::VectorXd::Constant(n, std::numeric_limits<double>::quiet_NaN())};
}

void VolumeRidgeSource::FinishTurn(LocationRecording& recording) {
  require_active("measure the marker's turn");
  if (!turn_where_ || recording.samples.size() != turn_volumes_.size()) {
    fail("the turn to measure has " + std::to_string(recording.samples.size()) + " frames, but " +
         std::to_string(turn_volumes_.size()) + " volumes were observed since it began");
  }
  TurnTrackingOptions options = config_.tracking;
  options.tracker.segmentation = config_.segmentation;
  options.tracker.segmentation.tip_direction = ShaftDirection(*turn_where_);
  options.tracker.segmentation.seed = turn_key_;
  options.tracker.detection = config_.detection;
  options.tracker.max_residual_mm = config_.max_residual_mm;
  options.initial_ridges = RidgePrediction{mean_ridges_, config_.prior_sigma_mm, config_.prior_margin_mm};
  std::vector<TurnReading> readings;
  for (std::size_t k = 0; k < recording.samples.size(); ++k) {
    readings.push_back({static_cast<double>(k) / config_.probe.volume_rate_hz, recording.samples[k].theta,
                        recording.samples[k].t});
  }
  const TurnVolumeReader read = [&](std::size_t k) {
    Volume v = turn_grid_;
    const std::vector<uint8_t>& grey = turn_volumes_[k];
    v.data.assign(grey.begin(), grey.end());
    return v;
  };
  last_turn_ = TrackTurn(solver_, recording.where, readings, read, VolumeGeometry{{0, 0, 0}, turn_grid_.spacing,
                                                                                  config_.probe.apex_im},
                         options);
  for (std::size_t k = 0; k < recording.samples.size(); ++k) recording.samples[k].l = last_turn_->recording.samples[k].l;
  turn_where_.reset();
  turn_volumes_.clear();
}

}  // namespace calbench::rigs
