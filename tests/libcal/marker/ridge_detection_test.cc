#include "libcal/marker/ridge_detection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <optional>

#include "tests/libcal/marker/marker_fixtures.h"
#include "tests/libcal/marker/synthetic_shaft_volume.h"
#include "tests/libcal/marker/twin_volumes.h"

namespace calbench {
namespace {

using testing::MakeShaftVolume;
using testing::AngleDeg;
using testing::SyntheticShaft;

// A synthetic shaft with the marker's ridges at f(theta) + t along frame A
// of the true axis.
struct SyntheticMarker {
  SyntheticShaft shaft;
  RigidTransform T_im_A;  // the truth
  Eigen::VectorXd l;
  Volume volume;
};

SyntheticMarker MakeMarker(const MarkerShape& shape, double theta, double first_ridge_mm, int drop_ridge = -1) {
  SyntheticMarker m;
  const std::array<int, 3> size{100, 56, 120};
  // Frame A depends on the voxel box only (MakeShaftVolume's grid).
  const Volume grid = Volume::Zeros(size, {0.301, 0.386, 0.314},
                                    {-0.5 * (size[0] - 1) * 0.301, -0.5 * (size[1] - 1) * 0.386, 8});
  m.T_im_A = *ShaftFrameA(grid, m.shaft.apex, m.shaft.point, m.shaft.direction);
  const Eigen::Vector3d z = m.shaft.direction.normalized();
  const double origin_s = (m.T_im_A.translation() - m.shaft.point).dot(z);
  const Eigen::VectorXd f = shape.Value(theta);
  m.l = f.array() + (first_ridge_mm - f.minCoeff());
  for (int i = 0; i < f.size(); ++i) {
    if (i != drop_ridge) m.shaft.ridge_s.push_back(m.l[i] + origin_s);
  }
  m.volume = MakeShaftVolume(m.shaft, size);
  return m;
}

class RidgeDetectionTest : public ::testing::Test {
 protected:
  RidgeDetectionTest() : solver_(testing::LoadMarker("stoll2012-example2")) {}

  RidgeDetection Detect(const SyntheticMarker& m, const RidgePrediction* prediction = nullptr) {
    ShaftSegmentationOptions seg_options;
    seg_options.tip_direction = m.shaft.direction;
    const ShaftSegmentation seg = SegmentShaft(m.volume, seg_options);
    EXPECT_TRUE(seg.ok()) << seg.reason;
    RidgeDetectionOptions options;
    options.surface_radius_mm = m.shaft.radius;
    // The synthetic ridges are spots on the top line, not tubes along the
    // shape's curves: nothing to follow beside it.
    options.lateral_slices = 0;
    return DetectRidges(m.volume, seg.frame, solver_, options, prediction);
  }

  PoseSolver solver_;
};

// The synthetic ridge echo is a Gaussian of sigma = ridge radius + blur =
// 0.6 mm along the axis; 30 % multiplicative speckle over the ~8 slice
// pixels across it moves its correlation peak by ~0.6 * 0.3 / sqrt(8) =
// 0.06 mm (1 sigma): ridges within 0.2 mm. Through the solve (Example 2:
// eps_theta = 0.74 rad/mm, eps_t = 1/sqrt(3)) that is 0.045 rad and 0.035
// mm: theta within 0.15 rad, t within 0.15 mm (3 sigma, plus the axis).
TEST_F(RidgeDetectionTest, MeasuresRidgesThetaAndT) {
  for (const double theta : {0.4, 2.5, 4.6}) {
    const SyntheticMarker m = MakeMarker(solver_.shape(), theta, 12);
    const RidgeDetection det = Detect(m);
    ASSERT_TRUE(det.ok()) << det.reason;
    // The refined axis: on the true one (the echoing top half pulled PCA
    // ~1 mm toward the apex), origin within 0.1 mm.
    EXPECT_LT((det.frame.origin() - m.T_im_A.translation()).norm(), 0.1) << theta;
    EXPECT_LT(AngleDeg(det.frame.z_axis(), m.shaft.direction), 0.5) << theta;
    EXPECT_LT(det.axis_shift_mm, -0.5) << "PCA's axis lies above the true one";
    ASSERT_EQ(det.l.size(), 3);
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(det.l[i], m.l[i], 0.2) << theta << " ridge " << i;
    const PoseSolution truth = solver_.Solve(m.l);
    EXPECT_NEAR(AngleDifference(det.pose.theta, theta), 0, 0.15);
    EXPECT_NEAR(det.pose.t, truth.t, 0.15);
    EXPECT_LT(det.pose.residual, 0.3);
    EXPECT_FALSE(det.ambiguous);
    // The slice for a report: its size, the contour, the likelihood.
    EXPECT_EQ(det.slice.pixels.size(), std::size_t(det.slice.rows * det.slice.columns));
    EXPECT_EQ(det.slice.contour.size(), std::size_t(det.slice.columns));
    // The edge is the steepest rise of the log-compressed echo: above the
    // surface, by less than the echo's reach at the 50 dB floor (3.4 sigma =
    // 1.2 mm for the 0.35 mm blur).
    EXPECT_GT(det.slice.surface_v, m.shaft.radius);
    EXPECT_LT(det.slice.surface_v, m.shaft.radius + 1.2);
  }
}

TEST_F(RidgeDetectionTest, PredictionLimitsTheSearch) {
  const SyntheticMarker m = MakeMarker(solver_.shape(), 1.3, 10);
  const RidgeDetection free = Detect(m);
  ASSERT_TRUE(free.ok()) << free.reason;
  RidgePrediction prediction;
  prediction.l = m.l.array() + 0.3;  // a filter's prediction, 0.3 mm off
  const RidgeDetection tracked = Detect(m, &prediction);
  ASSERT_TRUE(tracked.ok()) << tracked.reason;
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(tracked.l[i], free.l[i], 0.05);
  for (const RidgeCandidate& c : tracked.candidates) {
    EXPECT_GE(c.l, prediction.l.minCoeff() - prediction.search_margin_mm);
    EXPECT_LE(c.l, prediction.l.maxCoeff() + prediction.search_margin_mm);
  }
  // A prediction 12 mm off: the marker is outside the search range.
  prediction.l = m.l.array() + 12;
  const RidgeDetection lost = Detect(m, &prediction);
  EXPECT_EQ(lost.status, RidgeStatus::kTooFewRidges) << lost.reason;
}

TEST_F(RidgeDetectionTest, AMissingRidgeIsNamed) {
  const SyntheticMarker m = MakeMarker(solver_.shape(), 2.0, 12, /*drop_ridge=*/1);
  const RidgeDetection det = Detect(m);
  EXPECT_FALSE(det.ok());
  EXPECT_TRUE(det.status == RidgeStatus::kTooFewRidges || det.status == RidgeStatus::kNoValidCombination)
      << RidgeStatusName(det.status);
  EXPECT_NE(det.reason.find("3 ridges"), std::string::npos) << det.reason;
}

TEST_F(RidgeDetectionTest, AShaftWithoutMarkerHasTooFewRidges) {
  SyntheticMarker m = MakeMarker(solver_.shape(), 2.0, 12);
  m.shaft.ridge_s.clear();
  m.volume = MakeShaftVolume(m.shaft, m.volume.size);
  const RidgeDetection det = Detect(m);
  EXPECT_EQ(det.status, RidgeStatus::kTooFewRidges) << det.reason;
  EXPECT_LT(det.candidates.size(), 3u);
}

TEST_F(RidgeDetectionTest, NoSurfaceAndAxisOutsideAreNamed) {
  const SyntheticMarker m = MakeMarker(solver_.shape(), 2.0, 12);
  const ShaftFrame frame{m.T_im_A, 30};
  // The true axis in an empty volume: no surface edge anywhere.
  const Volume empty = Volume::Zeros(m.volume.size, m.volume.spacing, m.volume.origin);
  const RidgeDetection none = DetectRidges(empty, frame, solver_);
  EXPECT_EQ(none.status, RidgeStatus::kNoSurface);
  EXPECT_FALSE(none.reason.empty());
  // A volume whose data does not match its size.
  Volume broken = m.volume;
  broken.data.resize(100);
  const RidgeDetection invalid = DetectRidges(broken, frame, solver_);
  EXPECT_EQ(invalid.status, RidgeStatus::kInvalidVolume);
  EXPECT_NE(invalid.reason.find("DetectRidges"), std::string::npos) << invalid.reason;
  // An axis with 3 mm inside the volume cannot hold a 6 mm marker.
  const RidgeDetection short_axis = DetectRidges(m.volume, ShaftFrame{m.T_im_A, 3}, solver_);
  EXPECT_EQ(short_axis.status, RidgeStatus::kSliceOutsideVolume);
  EXPECT_FALSE(short_axis.reason.empty());
}


// The volume twin: ridges, theta, t and the marker pose against the truth.
// Tolerances: along z_A a ridge's echo is its 0.5 mm tube blurred by the
// lateral PSF (sigma 0.33 mm at 15 mm depth) and the 0.3 mm voxels; speckle
// moves its correlation peak by a fraction of that width, ~0.15 mm (1
// sigma; the twin's own test finds the raw maximum within 0.35 mm), more
// where the tube crosses the top line obliquely: ridges within 0.4 mm.
// Example 2's eps_theta = 0.74 rad/mm and eps_t = 1/sqrt(3) turn 0.15 mm
// per ridge into 0.11 rad and 0.09 mm: RMS theta within 0.15 rad, each
// within 0.35 rad (3 sigma); t within 0.25 mm. Frame A's origin: the peak
// line follows the steel's echo, which the sleeve's (0.2 mm outside it, over
// the marker) pulls outward by up to ~0.15 mm, plus the axis noise (0.2-0.5
// deg over the ~19 mm chord): within 0.3 mm. The marker's position adds t's
// error: within 0.5 mm (the paper's water tank: 0.7 mm mean).
class RidgeDetectionTwinTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    twin_ = new rigs::VolumeTwin(testing::SmallTwinProbe(), testing::PaperInstrument());
  }
  static void TearDownTestSuite() {
    delete twin_;
    twin_ = nullptr;
  }

  // Segments and detects with the settings a tracker would use.
  static RidgeDetection Track(const rigs::SimulatedVolume& shot, const PoseSolver& solver) {
    ShaftSegmentationOptions seg_options;
    seg_options.apex = twin_->probe().apex_im;
    seg_options.tip_direction = Eigen::Vector3d::UnitX();
    const ShaftSegmentation seg = SegmentShaft(shot.volume, seg_options);
    EXPECT_TRUE(seg.ok()) << seg.reason;
    RidgeDetectionOptions options;
    options.surface_radius_mm = twin_->instrument().shaft_radius_mm;  // the steel's echo dominates
    return DetectRidges(shot.volume, seg.frame, solver, options);
  }

  static rigs::VolumeTwin* twin_;
};
rigs::VolumeTwin* RidgeDetectionTwinTest::twin_ = nullptr;

TEST_F(RidgeDetectionTwinTest, RidgesThetaTAndMarkerPoseAgainstTheTruth) {
  const PoseSolver solver(twin_->instrument().shape);
  int measured = 0, tried = 0;
  double theta_sq = 0;
  for (const double theta : {0.3, 0.9, 1.5, 2.1, 2.9, 3.6, 4.2, 4.9, 5.5, 6.0}) {
    const rigs::SimulatedVolume shot =
        twin_->Render(testing::TwinMarkerPose({-4, 0.4, 15}, {1, 0, 0.15}, theta), std::uint64_t(tried));
    ++tried;
    ASSERT_TRUE(shot.truth.marker_in_view);
    const RidgeDetection det = Track(shot, solver);
    if (!det.ok()) {
      // Where two ridges cross the top line 2 mm apart and one runs
      // steeply across it, its echo can sink into the speckle: a named
      // miss (the filter coasts), never a wrong pose.
      EXPECT_EQ(det.status, RidgeStatus::kTooFewRidges) << theta << ": " << det.reason;
      continue;
    }
    ++measured;
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(det.l[i], shot.truth.ridge_positions[i], 0.4) << theta << " ridge " << i;
    const double theta_error = AngleDifference(det.pose.theta, shot.truth.theta);
    theta_sq += theta_error * theta_error;
    EXPECT_LT(std::abs(theta_error), 0.35) << theta;
    EXPECT_NEAR(det.pose.t, shot.truth.t, 0.25) << theta;
    EXPECT_LT((det.frame.origin() - shot.truth.T_im_A.translation()).norm(), 0.3) << theta;
    EXPECT_LT(AngleDeg(det.frame.z_axis(), shot.truth.axis_direction_im), 1.0) << theta;
    const RigidTransform T_im_M = det.frame.T_im_A * MarkerTransformInA(det.pose.theta, det.pose.t);
    EXPECT_LT((T_im_M.translation() - shot.truth.T_im_M.translation()).norm(), 0.5) << theta;
    EXPECT_FALSE(det.ambiguous) << theta;
  }
  EXPECT_GE(measured, 8) << "of " << tried;
  EXPECT_LT(std::sqrt(theta_sq / std::max(1, measured)), 0.15);
}

TEST_F(RidgeDetectionTwinTest, FewerRidgesThanTheShapeAreNamed) {
  // The twin's marker has 3 ridges; the tracker is given a 4-ridge shape
  // (Example 4): a wrong calibration document, or a ridge lost.
  const PoseSolver four(testing::LoadMarker("stoll2012-example4"));
  const rigs::SimulatedVolume shot = twin_->Render(testing::TwinMarkerPose({-4, 0.4, 15}, {1, 0, 0.15}, 2.9), 0);
  const RidgeDetection det = Track(shot, four);
  EXPECT_FALSE(det.ok());
  EXPECT_TRUE(det.status == RidgeStatus::kTooFewRidges || det.status == RidgeStatus::kNoValidCombination)
      << RidgeStatusName(det.status) << ": " << det.reason;
  EXPECT_NE(det.reason.find("4"), std::string::npos) << det.reason;
}


// Ridge localisation along the axis in the marker-volume bench's volumes
// (fixtures/benches/marker-volume-sim.json: the x4 probe to 90 mm with a
// 40 deg, 16 mm elevation aperture, its 80 x 48 x 96 voxel box about the
// marker), at a shallow and a deep calibration location (z = 35 and 65 mm,
// pitch 45 deg: the shaft runs along elevation and depth, so a ridge's echo
// along it is the elevational PSF, 0.95 and 1.6 mm FWHM there, with the
// axial one), over a turn of 48 frames. The detection runs on the true axis
// (surface_radius NaN, as the turn tracker's detections on the turn's
// axis) with the true ridges as the prediction (a track's), so what is
// measured is the localisation along the axis alone. Per ridge the error
// l - l_true has a smooth part over the turn (its mean is the acoustic
// shift -- the tube echoes from its top, blurred by a PSF that widens with
// depth; the rest the neighbours' pull): a Fourier series of 3 harmonics,
// what the shape calibration fits, is removed, and the residual's RMS (for
// the fit's degrees of freedom) is the per-frame noise the calibrated solve
// sees. It is speckle: with the pose held (only the electronic noise
// changing) it is 0.045 mm; from frame to frame of the turn (0.13 rad, the
// sleeve moving 0.22 mm under the beam) it is uncorrelated (lag-1
// correlation 0.15).
struct LocalisationError {
  int frames = 0, measured = 0;
  double rms = 0;   // about each ridge's smooth part, mm
};

class RidgeLocalisationTest : public ::testing::Test {
 protected:
  static constexpr int kFrames = 48;
  static constexpr int kHarmonics = 3;
  // A detection farther off than this is a wrong candidate, not noise (the
  // acoustic shift at 65 mm is ~0.5 mm, the noise ~0.3 mm).
  static constexpr double kGrossMm = 1.2;

  // Per frame the volume, the true axis' frame A and the truth.
  struct Shot {
    rigs::SimulatedVolume volume;
    ShaftFrame frame;
    double theta = 0;
  };
  static std::vector<Shot> Render(double depth_mm) {
    const MarkerShape shape = testing::PaperInstrument().shape;
    rigs::VolumeProbe probe = rigs::ReadVolumeProbeFile(std::string(CALBENCH_FIXTURES_DIR) + "/transducers/x4-volume.json");
    probe.depth_mm = 90;
    probe.elevation_opening_deg = 40;
    probe.elevation_aperture_mm = 16;
    probe.elevation_near_fwhm_mm = 0.5;
    probe.size = {80, 48, 96};
    const double phi = std::numbers::pi / 4;
    const Eigen::Vector3d u(0, std::cos(phi), std::sin(phi)), where(15, 0, depth_mm);
    Eigen::VectorXd mean_f = Eigen::VectorXd::Zero(shape.ridges());
    for (int k = 0; k < 64; ++k) mean_f += shape.Value(2 * std::numbers::pi * k / 64) / 64;
    const Eigen::Vector3d centre = where + 0.5 * (mean_f.minCoeff() + mean_f.maxCoeff()) * u;
    for (int a = 0; a < 3; ++a) probe.origin_im[a] = centre[a] - 0.5 * (probe.size[std::size_t(a)] - 1) * probe.spacing[a];
    const rigs::VolumeTwin twin(probe, testing::PaperInstrument());
    std::vector<Shot> shots;
    for (int k = 0; k < kFrames; ++k) {
      Shot shot;
      shot.theta = 0.1 + 2 * std::numbers::pi * k / kFrames;
      shot.volume = twin.Render(twin.MarkerPose(where + 0.4 * u, u, shot.theta), std::uint64_t(k));
      const std::optional<ShaftFrame> frame = ShaftFrameFromAxis(
          shot.volume.volume, Line3{shot.volume.truth.axis_point_im, shot.volume.truth.axis_direction_im}, probe.apex_im);
      EXPECT_TRUE(frame.has_value());
      if (!frame) continue;
      shot.frame = *frame;
      shots.push_back(std::move(shot));
    }
    return shots;
  }

  static LocalisationError Measure(const std::vector<Shot>& shots, const RidgeDetectionOptions& options) {
    const PoseSolver solver(testing::PaperInstrument().shape);
    const int n = solver.shape().ridges();
    std::vector<Eigen::VectorXd> errors;
    std::vector<double> thetas;
    LocalisationError out;
    for (const Shot& shot : shots) {
      ++out.frames;
      const rigs::VolumeTruth& truth = shot.volume.truth;
      const RidgePrediction prediction{truth.ridge_positions, 0.5, 4};
      const RidgeDetection det = DetectRidges(shot.volume.volume, shot.frame, solver, options, &prediction);
      if (!det.ok()) continue;
      const Eigen::VectorXd e = det.l - truth.ridge_positions;
      if (e.cwiseAbs().maxCoeff() > kGrossMm) continue;
      errors.push_back(e);
      thetas.push_back(shot.theta);
    }
    out.measured = int(errors.size());
    const int p = 2 * kHarmonics + 1;
    if (out.measured < 2 * p) return out;
    Eigen::MatrixXd basis(out.measured, p);
    for (int m = 0; m < out.measured; ++m) {
      basis(m, 0) = 1;
      for (int h = 1; h <= kHarmonics; ++h) {
        basis(m, 2 * h - 1) = std::cos(h * thetas[std::size_t(m)]);
        basis(m, 2 * h) = std::sin(h * thetas[std::size_t(m)]);
      }
    }
    double sq = 0;
    for (int i = 0; i < n; ++i) {
      Eigen::VectorXd e(out.measured);
      for (int m = 0; m < out.measured; ++m) e[m] = errors[std::size_t(m)][i];
      sq += (e - basis * basis.colPivHouseholderQr().solve(e)).squaredNorm();
    }
    out.rms = std::sqrt(sq / double((out.measured - p) * n));
    return out;
  }
};

// Measured (central slice only -> along the ridges' curves, step 7):
// 35 mm: 0.24 -> 0.15 mm, 65 mm: 0.32 -> 0.27 mm, ~40 and ~36 of 48 frames.
// Each RMS has ~100 degrees of freedom (3 ridges x ~35 frames - the fit):
// a relative standard error of 1 / sqrt(2 x 100) = 7 %, so the bounds are
// the measurement + 3 sigma (20 %); the refinement's gain at 35 mm (0.62)
// is bounded at 0.8, beyond those 3 sigma of either side (the two RMS are
// of the same frames, so their ratio is known better still). At 65 mm
// the PSF along the shaft (1.6 mm FWHM elevationally) spans most of the
// lateral offsets' speckle too, so the gain is small there: only "no
// worse" is asserted. The floor: the electronic noise alone (0.045 mm).
TEST_F(RidgeLocalisationTest, RidgesAlongTheirCurvesHaveLessPerFrameErrorAtTwoDepths) {
  RidgeDetectionOptions central;
  central.lateral_slices = 0;
  central.min_height_mm = 0;  // the prediction picks the ridges; measured is where they lie
  RidgeDetectionOptions along = central;
  along.lateral_slices = RidgeDetectionOptions{}.lateral_slices;
  ASSERT_GT(along.lateral_slices, 0);
  struct Depth {
    double depth_mm, bound_mm, max_gain;
  };
  for (const Depth& d : {Depth{35, 0.18, 0.8}, Depth{65, 0.33, 1.0}}) {
    const std::vector<Shot> shots = Render(d.depth_mm);
    ASSERT_EQ(int(shots.size()), kFrames);
    const LocalisationError before = Measure(shots, central), after = Measure(shots, along);
    RecordProperty("ridge_error_mm_at_" + std::to_string(int(d.depth_mm)),
                   std::to_string(before.rms) + " -> " + std::to_string(after.rms));
    EXPECT_GE(after.measured, kFrames * 7 / 10) << d.depth_mm;
    EXPECT_LE(after.rms, d.bound_mm) << d.depth_mm;
    EXPECT_GT(after.rms, 0.045) << d.depth_mm;
    EXPECT_LE(after.rms, d.max_gain * before.rms) << d.depth_mm << ": " << before.rms << " -> " << after.rms;
  }
}

}  // namespace
}  // namespace calbench
