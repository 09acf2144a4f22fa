#include "rigs/ultrasound/volume_twin.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numbers>

#include "libcal/io/document_error.h"

namespace calbench::rigs {
namespace {

namespace fs = std::filesystem;
const fs::path kFixtures = CALBENCH_FIXTURES_DIR;
constexpr double kPi = std::numbers::pi;

// The paper's probe on a smaller grid (same spacing, 64 x 40 x 96 voxels,
// 19 x 15 x 30 mm) so a render costs a few ms.
VolumeProbe SmallProbe() {
  VolumeProbe p = ReadVolumeProbeFile((kFixtures / "transducers/x4-volume.json").string());
  p.size = {64, 40, 96};
  p.origin_im = {-0.5 * 63 * p.spacing.x(), -0.5 * 39 * p.spacing.y(), 0};
  p.depth_mm = 30;
  return p;
}

MarkedInstrument PaperInstrument() {
  return MarkedInstrument{ReadMarkerShapeFile((kFixtures / "markers/stoll2012-example2.json").string())};
}

// Amplitude of a grey level (the inverse of the log compression); 0 for
// grey 0 (clamped: anything under the dynamic range).
double Amplitude(const VolumeScanSettings& s, float grey) {
  if (grey <= 0) return 0;
  return std::pow(10.0, (grey * s.dynamic_range_db / 255 - s.gain_db - s.dynamic_range_db) / 20);
}

TEST(VolumeTwinTest, FixtureHoldsThePapersProbe) {
  const VolumeProbe p = ReadVolumeProbeFile((kFixtures / "transducers/x4-volume.json").string());
  EXPECT_EQ(p.center_frequency_mhz, 4);
  EXPECT_EQ(p.depth_mm, 50);
  EXPECT_EQ(p.volume_rate_hz, 20);
  EXPECT_EQ(p.spacing, Eigen::Vector3d(0.301, 0.386, 0.314));
  // The grid is centred on the apex laterally and elevationally.
  EXPECT_NEAR(p.origin_im.x() + 0.5 * (p.size[0] - 1) * p.spacing.x(), 0, 1e-9);
  EXPECT_NEAR(p.origin_im.y() + 0.5 * (p.size[1] - 1) * p.spacing.y(), 0, 1e-9);
  // A typo is named by file and key.
  nlohmann::json j = ReadJsonFile((kFixtures / "transducers/x4-volume.json").string());
  j["spacing_mm"][1] = 386;
  try {
    VolumeProbeFromJson(JsonNode(j, "probe.json"));
    ADD_FAILURE();
  } catch (const DocumentError& e) {
    EXPECT_EQ(e.pointer(), "/spacing_mm/1") << e.what();
  }
  j = ReadJsonFile((kFixtures / "transducers/x4-volume.json").string());
  j["depth"] = 5;
  EXPECT_THROW(VolumeProbeFromJson(JsonNode(j, "probe.json")), DocumentError);
}

TEST(VolumeTwinTest, TruthFollowsThePapersFrames) {
  const VolumeTwin twin(SmallProbe(), PaperInstrument());
  const Eigen::Vector3d d(std::cos(0.3), 0.1, std::sin(0.3));
  const RigidTransform T_im_M = twin.MarkerPose({-2, 0.5, 15}, d, 1.2);
  const VolumeTruth truth = twin.Truth(T_im_M, 7);
  ASSERT_TRUE(truth.shaft_in_view);
  EXPECT_NEAR(truth.time_s, 7 / 20.0, 1e-12);
  EXPECT_NEAR(truth.theta, 1.2, 1e-9);
  // T_im_M = T_im_A T_A_M(theta, t), A's origin on the volume boundary.
  const RigidTransform back = truth.T_im_A * MarkerTransformInA(truth.theta, truth.t);
  EXPECT_NEAR((back.matrix() - T_im_M.matrix()).norm(), 0, 1e-9);
  const Volume grid = twin.EmptyVolume();
  const Eigen::Vector3d o = grid.VoxelCoordinates(truth.axis_point_im);
  EXPECT_NEAR(o.x(), 0, 1e-9);  // the shaft comes in from -x
  EXPECT_GT(truth.t, 0);
  // Ridges: l = f(theta) + t on the top line, in im.
  const Eigen::VectorXd f = twin.instrument().shape.Value(1.2);
  ASSERT_EQ(truth.ridges_im.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(truth.ridge_positions[i], f[i] + truth.t, 1e-12);
    const Eigen::Vector3d p_A = truth.T_im_A.inverse() * truth.ridges_im[std::size_t(i)];
    EXPECT_NEAR((p_A - Eigen::Vector3d(0, twin.instrument().RidgeCentreRadius(), truth.ridge_positions[i])).norm(), 0,
                1e-9);
    // The top faces the apex: the ridge is nearer the apex than the axis is.
    const Eigen::Vector3d on_axis = truth.axis_point_im + truth.ridge_positions[i] * truth.axis_direction_im;
    EXPECT_LT(truth.ridges_im[std::size_t(i)].norm(), on_axis.norm());
  }
  EXPECT_TRUE(truth.marker_in_view);
  // By hand: a level shaft along x below the apex, y_M along +y: frame A
  // has y_A = -z (up, to the apex), x_A = y_A x z_A = -y, so y_M = -x_A is
  // the roll theta = pi / 2; t is M's distance from the grid's x edge.
  Eigen::Matrix3d R;
  R.col(0) = -Eigen::Vector3d::UnitZ();
  R.col(1) = Eigen::Vector3d::UnitY();
  R.col(2) = Eigen::Vector3d::UnitX();
  const VolumeTruth level = twin.Truth(RigidTransform(R, Eigen::Vector3d(1, 0, 12)), 0);
  EXPECT_NEAR(level.theta, kPi / 2, 1e-12);
  EXPECT_NEAR(level.t, 1 - grid.origin.x(), 1e-12);
  EXPECT_NEAR((level.T_im_A.rotation().col(1) + Eigen::Vector3d::UnitZ()).norm(), 0, 1e-12);
  EXPECT_NEAR((twin.MarkerPose({1, 0, 12}, {1, 0, 0}, kPi / 2).matrix() - RigidTransform(R, Eigen::Vector3d(1, 0, 12)).matrix()).norm(), 0, 1e-12);
}

// The paper's set-up on the small grid: shaft along x at 15 mm depth.
class RenderedMarker : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    twin_ = std::make_unique<VolumeTwin>(SmallProbe(), PaperInstrument());
    // M 4 mm before the grid centre so that the ridges (f in 0 .. 10 mm) straddle it.
    shot_ = std::make_unique<SimulatedVolume>(twin_->Render(twin_->MarkerPose({-4, 0.4, 15}, {1, 0, 0.15}, 0.9), 3));
  }
  static void TearDownTestSuite() {
    twin_.reset();
    shot_.reset();
  }
  static std::unique_ptr<VolumeTwin> twin_;
  static std::unique_ptr<SimulatedVolume> shot_;
};
std::unique_ptr<VolumeTwin> RenderedMarker::twin_;
std::unique_ptr<SimulatedVolume> RenderedMarker::shot_;

TEST_F(RenderedMarker, BrightVoxelsLieOnTheShaft) {
  const Volume& v = shot_->volume;
  const VolumeTruth& truth = shot_->truth;
  ASSERT_TRUE(truth.marker_in_view);
  // Bright: within 20 dB of the brightest voxel.
  const float top = *std::max_element(v.data.begin(), v.data.end());
  const float threshold = top - float(20 * 255 / twin_->settings().dynamic_range_db);
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < v.size[2]; ++k)
    for (int j = 0; j < v.size[1]; ++j)
      for (int i = 0; i < v.size[0]; ++i)
        if (v.at(i, j, k) >= threshold) points.push_back(v.Position(i, j, k));
  ASSERT_GT(points.size(), 200u);
  // Every bright voxel is on the instrument: within its outer radius plus
  // three elevational PSF sigmas (the widest, ~0.6 mm at 15 mm) of the axis.
  const double reach = twin_->instrument().RidgeCentreRadius() + twin_->instrument().ridge_radius_mm +
                       3 * twin_->PsfSigmas(16).y();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3d r = p - truth.axis_point_im;
    EXPECT_LT((r - truth.axis_direction_im * truth.axis_direction_im.dot(r)).norm(), reach);
    mean += p;
  }
  mean /= double(points.size());
  Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
  for (const auto& p : points) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> pca(cov);
  const Eigen::Vector3d axis = pca.eigenvectors().col(2);
  // The bright set is the shaft's top over the 19 mm chord, ~3 mm wide,
  // in clumps (the ridges' and the steel's specular highlights, speckle):
  // clump centroids ~0.4 mm off the strip's centre line at its two ends
  // tilt it by atan(0.8 / 19) = 2.4 deg. Over 81 poses (3 seeds, 9 rolls,
  // 3 pitches) the largest error was 1.9 deg.
  const double angle = std::acos(std::min(1.0, std::abs(axis.dot(truth.axis_direction_im))));
  EXPECT_LT(angle, 2.5 * kPi / 180) << "PCA axis off by " << angle * 180 / kPi << " deg";
}

TEST(VolumeTwinTest, RidgeMaximaAreAtTheTrueRidges) {
  // Along the line of the tubes' tops (A: (0, r_c + rho, z)), averaged over
  // a 0.6 x 0.4 mm patch of the cross-section against the speckle: the
  // ridges' echo maxima. Six rolls, shaft pitched 0.3 rad, marker at 12 mm.
  const VolumeTwin twin(SmallProbe(), PaperInstrument());
  const double r_top = twin.instrument().RidgeCentreRadius() + twin.instrument().ridge_radius_mm;
  double sum2 = 0;
  int n = 0;
  for (double theta = 0.4; theta < 6.2; theta += 1.0) {
    const SimulatedVolume shot =
        twin.Render(twin.MarkerPose({-4, 0.4, 12}, {std::cos(0.3), 0, std::sin(0.3)}, theta), 3);
    ASSERT_TRUE(shot.truth.marker_in_view) << theta;
    for (int i = 0; i < 3; ++i) {
      // The brightest point within +-0.9 mm (ridges are >= 2 mm apart).
      double best = -1, best_z = 0;
      for (double dz = -0.9; dz <= 0.9; dz += 0.02) {
        const double z = shot.truth.ridge_positions[i] + dz;
        double value = 0;
        for (double xa : {-0.3, 0.0, 0.3})
          for (double ya : {-0.2, 0.0, 0.2}) value += shot.volume.Sample(shot.truth.T_im_A * Eigen::Vector3d(xa, r_top + ya, z));
        if (value > best) {
          best = value;
          best_z = z;
        }
      }
      const double e = best_z - shot.truth.ridge_positions[i];
      // Along z_A the ridge's echo is its 0.5 mm tube blurred by the
      // lateral PSF (sigma 0.3 mm at 12 mm) and the 0.3 mm voxels; the
      // sleeve's speckle under it moves the maximum. Over 234 ridges (3
      // seeds, 9 rolls, 3 pitches) this estimate's error is 0.20 mm RMS,
      // 0.64 mm at most: each within 0.7 mm (2 voxels), the RMS within 0.3.
      EXPECT_LT(std::abs(e), 0.7) << "ridge " << i << " theta " << theta;
      sum2 += e * e;
      ++n;
    }
  }
  EXPECT_LT(std::sqrt(sum2 / n), 0.3);
}

TEST(VolumeTwinTest, FieldOfViewIsRespected) {
  // A speckled background (water with scatterers, RMS 0.1 = -20 dB, grey
  // ~153): inside the pyramid nearly every voxel echoes (Rayleigh: P(a <
  // 0.032 rms, under the 50 dB range) = 0.1 %), outside every one is 0 --
  // also where the shaft (through the corner of the grid) passes.
  MarkedInstrument m = PaperInstrument();
  m.echo.water = 0.1;
  const VolumeTwin twin(SmallProbe(), m);
  const Volume v = twin.Render(twin.MarkerPose({-8, 0, 3}, {1, 0, 0}, 0.3), 0).volume;
  int outside = 0, inside = 0, dark_inside = 0;
  for (int k = 0; k < v.size[2]; ++k)
    for (int j = 0; j < v.size[1]; ++j)
      for (int i = 0; i < v.size[0]; ++i) {
        if (twin.InFieldOfView(v.Position(i, j, k))) {
          ++inside;
          dark_inside += v.at(i, j, k) == 0.f;
        } else {
          ++outside;
          ASSERT_EQ(v.at(i, j, k), 0.f) << i << " " << j << " " << k;
        }
      }
  EXPECT_GT(outside, 20000);  // the pyramid leaves the grid's upper corners empty
  EXPECT_GT(inside, 50000);
  EXPECT_LT(dark_inside, inside / 100);
  // The pyramid: apex at the origin, 60 x 30 deg, 30 mm range.
  EXPECT_TRUE(twin.InFieldOfView({0, 0, 29.9}));
  EXPECT_FALSE(twin.InFieldOfView({0, 0, 30.1}));
  EXPECT_TRUE(twin.InFieldOfView({0.99 * 10 * std::tan(kPi / 6), 0, 10}));
  EXPECT_FALSE(twin.InFieldOfView({1.01 * 10 * std::tan(kPi / 6), 0, 10}));
  EXPECT_FALSE(twin.InFieldOfView({0, 1.01 * 10 * std::tan(kPi / 12), 10}));
}

TEST_F(RenderedMarker, ReproducibleWithTheSeed) {
  const RigidTransform pose = shot_->truth.T_im_M;
  EXPECT_EQ(twin_->Render(pose, 3).volume.data, shot_->volume.data);
  // Another volume index: other noise, same instrument echo.
  const Volume other = twin_->Render(pose, 4).volume;
  EXPECT_NE(other.data, shot_->volume.data);
  double diff = 0;
  std::size_t bright = 0;
  for (std::size_t n = 0; n < other.data.size(); ++n) {
    if (shot_->volume.data[n] > 180) {
      diff = std::max(diff, double(std::abs(other.data[n] - shot_->volume.data[n])));
      ++bright;
    }
  }
  ASSERT_GT(bright, 100u);
  // Grey 180 is -15 dB, the noise -48 dB: it moves such a voxel by ~0.2 dB
  // (1 grey level) RMS; 6 is beyond the largest of a few hundred.
  EXPECT_LT(diff, 6);
  // Another seed: other noise.
  VolumeScanSettings s;
  s.seed = 2;
  const VolumeTwin twin2(SmallProbe(), PaperInstrument(), s);
  EXPECT_NE(twin2.Render(pose, 3).volume.data, shot_->volume.data);
}

TEST(VolumeTwinTest, PsfWidensWithDepth) {
  // A thin steel wire along y (elevation) imaged at two depths: its lateral
  // echo profile is the PSF's lateral profile (the wire is 0.1 mm thick);
  // its axial profile the axial PSF, the same at both depths.
  VolumeProbe probe = SmallProbe();
  MarkedInstrument wire = PaperInstrument();
  wire.shaft_radius_mm = 0.05;
  wire.sleeve_thickness_mm = 0;
  wire.echo.ridge = 0;
  wire.echo.shaft_diffuse = 0;
  wire.shaft_begin_mm = -100;
  VolumeScanSettings quiet;
  quiet.noise = 1e-7;
  quiet.dynamic_range_db = 120;  // the PSF's tails, not clamped
  const VolumeTwin twin(probe, wire, quiet);
  double previous_lateral = 0;
  for (double depth : {8.0, 28.0}) {
    // The wire along +y through (0.1, ., depth): its tip beyond the grid.
    const RigidTransform pose = twin.MarkerPose({0.1, -20, depth}, {0, 1, 0}, 0);
    const Volume v = twin.Render(pose, 0).volume;
    const int j = v.size[1] / 2;
    // Second moments of the intensity (amplitude^2) across x and along z at j.
    const int k0 = int(std::lround((depth - v.origin.z()) / v.spacing.z()));
    auto moment = [&](int axis) {
      double s0 = 0, s1 = 0, s2 = 0;
      for (int n = -12; n <= 12; ++n) {
        const int i = axis == 0 ? v.size[0] / 2 + n : v.size[0] / 2;
        const int k = axis == 0 ? k0 : k0 + n;
        if (!v.InBounds(i, j, k + 3) || !v.InBounds(i, j, k - 3)) continue;
        double best = 0;  // the profile's peak over the other axis (the wire's top)
        for (int m = -3; m <= 3; ++m) {
          const double a = Amplitude(quiet, v.at(axis == 0 ? i : i + m, j, axis == 0 ? k + m : k));
          best = std::max(best, a * a);
        }
        const double x = axis == 0 ? v.Position(i, j, k).x() : v.Position(i, j, k).z();
        s0 += best;
        s1 += best * x;
        s2 += best * x * x;
      }
      return std::sqrt(s2 / s0 - (s1 / s0) * (s1 / s0));
    };
    const Eigen::Vector3d sigma = twin.PsfSigmas(depth);
    // Intensity is amplitude^2: its sigma is the amplitude's / sqrt 2; the
    // trilinear splat adds a voxel-wide box (sigma h / sqrt 6 in amplitude).
    const double lateral = moment(0) * std::sqrt(2.0);
    const double expected_lateral = std::hypot(sigma.x(), probe.spacing.x() / std::sqrt(6.0));
    EXPECT_NEAR(lateral, expected_lateral, 0.15 * expected_lateral) << "depth " << depth;
    // 0.26 -> 0.37 mm between 8 and 28 mm (the near-field width 0.5 mm
    // FWHM dominates near the probe).
    EXPECT_GT(lateral, previous_lateral * 1.2);
    // The axial width stays the pulse's (0.6 mm FWHM) at every depth.
    const double axial = moment(1) * std::sqrt(2.0);
    const double expected_axial = std::hypot(sigma.z(), probe.spacing.z() / std::sqrt(6.0));
    EXPECT_NEAR(axial, expected_axial, 0.15 * expected_axial) << "depth " << depth;
    previous_lateral = lateral;
  }
}

TEST(VolumeTwinTest, MarkerOutOfViewIsReported) {
  const VolumeTwin twin(SmallProbe(), PaperInstrument());
  // The shaft crosses the volume but the marker is 30 mm beyond it (+x).
  const VolumeTruth far = twin.Truth(twin.MarkerPose({40, 0, 15}, {1, 0, 0}, 0.5), 0);
  EXPECT_TRUE(far.shaft_in_view);
  EXPECT_FALSE(far.marker_in_view);
  EXPECT_EQ(std::count(far.ridge_visible.begin(), far.ridge_visible.end(), true), 0);
  // Partly in: at theta = 0.5 the ridges are at f = 1.6, 5.6, 7.8 mm from
  // M; with M at x = 1.5 the last (x = 9.3) is inside the grid (to 9.5)
  // but outside the 60 deg pyramid (8.7 at 15 mm depth).
  const VolumeTruth half = twin.Truth(twin.MarkerPose({1.5, 0, 15}, {1, 0, 0}, 0.5), 0);
  EXPECT_TRUE(half.ridge_visible[0]);
  EXPECT_FALSE(half.ridge_visible[2]);
  EXPECT_FALSE(half.marker_in_view);
  EXPECT_GT(std::count(half.ridge_visible.begin(), half.ridge_visible.end(), true), 0);
  // The whole instrument outside (above the probe face): nothing in view, nothing rendered.
  const SimulatedVolume none = twin.Render(twin.MarkerPose({0, 0, -30}, {1, 0, 0}, 0), 0);
  EXPECT_FALSE(none.truth.shaft_in_view);
  EXPECT_FALSE(none.truth.marker_in_view);
  EXPECT_LT(*std::max_element(none.volume.data.begin(), none.volume.data.end()), 100.f);  // noise only
}

TEST(VolumeTwinTest, RobotHoldsTheInstrument) {
  SimRobotConfig config;
  config.dh[0] = {0, -kPi / 2, 300, 0};
  config.dh[1] = {250, 0, 0, -kPi / 2};
  config.dh[2] = {0, kPi / 2, 0, kPi / 2};
  config.dh[3] = {0, -kPi / 2, 250, 0};
  config.dh[4] = {0, kPi / 2, 0, 0};
  config.dh[5] = {0, 0, 80, 0};
  config.repeatability = 0;
  auto clock = std::make_shared<SimClock>();
  SimRobot robot("arm", config, clock);
  robot.configure();
  robot.activate();
  const VolumeTwin twin(SmallProbe(), PaperInstrument());
  InstrumentMount mount;
  mount.T_wrist_M = RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 120));
  // Put the probe so that the marker is at 15 mm depth, shaft along x.
  const RigidTransform wanted = twin.MarkerPose({-4, 0, 15}, {1, 0, 0}, 0.7);
  mount.T_im_base = wanted * (robot.true_T_base_wrist() * mount.T_wrist_M).inverse();
  const SimulatedVolume shot = twin.Render(robot, mount, 5);
  EXPECT_NEAR((shot.truth.T_im_M.matrix() - wanted.matrix()).norm(), 0, 1e-9);
  EXPECT_NEAR(shot.truth.theta, 0.7, 1e-9);
  EXPECT_EQ(shot.volume.data, twin.Render(wanted, 5).volume.data);
}

TEST(VolumeTwinTest, BadSettingsAreRefused) {
  VolumeProbe p = SmallProbe();
  p.spacing.x() = 0;
  EXPECT_THROW(VolumeTwin(p, PaperInstrument()), std::invalid_argument);
  MarkedInstrument m = PaperInstrument();
  m.shaft_end_mm = m.shaft_begin_mm - 1;
  EXPECT_THROW(VolumeTwin(SmallProbe(), m), std::invalid_argument);
  const VolumeTwin twin(SmallProbe(), PaperInstrument());
  EXPECT_THROW(twin.Truth(RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 1e6))),
               std::invalid_argument);
}

}  // namespace
}  // namespace calbench::rigs
