// Issue 12's acceptance on the simulated bench: the marker-sim bench runs
// the protocol (15 calibration locations, 3 turns each, 20 held-out
// locations, 1 turn each), the shape is calibrated from the ridge recording
// the run wrote, and the held-out errors are compared with the nominal
// shape's and with the noise floor of eqs. (20)-(21).
#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <random>
#include <stdexcept>

#include "libcal/marker/design_analysis.h"
#include "libcal/marker/pose_solve.h"
#include "libcal/marker/ridge_recording.h"
#include "libcal/marker/shape_calibration.h"
#include "rigs/protocol/marker_protocol.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
constexpr double kPi = std::numbers::pi;

struct Rms {
  double sum = 0, count = 0;
  void Add(double e) { sum += e * e, count += 1; }
  double Value() const { return std::sqrt(sum / count); }
};

class ShapeCalibrationBench : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("calbench-marker-bench-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    const fs::path fixtures = CALBENCH_FIXTURES_DIR;
    const fs::path bench = fixtures / "benches" / "marker-sim.json";
    rig_ = new rigs::MarkerRig(rigs::LoadMarkerRig(bench, fixtures));
    rigs::RunControl control;
    const rigs::RunResult r = rigs::StartMarkerRun(*rig_, rig_->acquisition, *dir_ / "run",
                                                   {"test", "tester", bench, rig_->bench.sha256}, control);
    if (r.status != rigs::RunStatus::completed) throw std::runtime_error("the bench run did not complete: " + r.message);
    recording_ = new RidgeRecording(ReadRidgeRecording(rigs::MarkerRunRecording(*dir_ / "run")));
    design_ = new MarkerShape(ReadMarkerShapeFile(recording_->shape_fixture));
    calibration_ = new ShapeCalibration(ShapeCalibration::Fit(*design_, recording_->calibration));
  }
  static void TearDownTestSuite() {
    delete calibration_;
    delete design_;
    delete recording_;
    delete rig_;
    fs::remove_all(*dir_);
    delete dir_;
  }

  static fs::path* dir_;
  static rigs::MarkerRig* rig_;
  static RidgeRecording* recording_;
  static MarkerShape* design_;
  static ShapeCalibration* calibration_;
};
fs::path* ShapeCalibrationBench::dir_ = nullptr;
rigs::MarkerRig* ShapeCalibrationBench::rig_ = nullptr;
RidgeRecording* ShapeCalibrationBench::recording_ = nullptr;
MarkerShape* ShapeCalibrationBench::design_ = nullptr;
ShapeCalibration* ShapeCalibrationBench::calibration_ = nullptr;

TEST_F(ShapeCalibrationBench, TheRunRecordsTheFifteenPaperLocationsAndTwentyHeldOutInsideTheirSpan) {
  ASSERT_EQ(recording_->calibration.size(), 15u);
  ASSERT_EQ(recording_->validation.size(), 20u);
  for (const LocationRecording& l : recording_->validation) {
    EXPECT_LE(std::abs(l.where.x), 15);
    EXPECT_LE(std::abs(l.where.z - 50), 15);
    EXPECT_LE(std::abs(l.where.phi - kPi / 4), kPi / 12);
  }
  EXPECT_EQ(recording_->shape_id, "stoll2012-example2");
}

TEST_F(ShapeCalibrationBench, SystematicHeldOutErrorsAfterCorrectionAreAFifthOfTheNominalShapes) {
  // The systematic part alone: the twin's noiseless ridges at each held-out
  // location (true shape + acoustic shift) for 25 random (theta, t), solved
  // with the nominal and the corrected shape. Noise would hide it: the
  // noisy errors are bounded by the floor below.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> theta(0, 2 * kPi), t(-5, 5);
  const PoseSolver nominal(*design_);
  Rms nominal_theta, nominal_t, corrected_theta, corrected_t;
  for (const LocationRecording& l : recording_->validation) {
    const PoseSolver corrected(calibration_->CorrectedShape(l.where));
    for (int k = 0; k < 25; ++k) {
      const double th = theta(rng), tt = t(rng);
      const Eigen::VectorXd ridges = rig_->twin->TrueRidges(l.where, th, tt);
      const PoseSolution p = nominal.Solve(ridges), c = corrected.Solve(ridges);
      nominal_theta.Add(AngleDifference(p.theta, th));
      nominal_t.Add(p.t - tt);
      corrected_theta.Add(AngleDifference(c.theta, th));
      corrected_t.Add(c.t - tt);
    }
  }
  RecordProperty("nominal_theta_rms_rad", std::to_string(nominal_theta.Value()));
  RecordProperty("nominal_t_rms_mm", std::to_string(nominal_t.Value()));
  RecordProperty("method1_theta_rms_rad", std::to_string(corrected_theta.Value()));
  RecordProperty("method1_t_rms_mm", std::to_string(corrected_t.Value()));
  EXPECT_LE(corrected_theta.Value(), nominal_theta.Value() / 5);
  EXPECT_LE(corrected_t.Value(), nominal_t.Value() / 5);
}

TEST_F(ShapeCalibrationBench, HeldOutFramesAfterCorrectionAreWithinTwiceTheNoiseFloor) {
  // The recorded held-out frames, as a user's bench would check them: theta
  // against the axis reading, t against the recorded 0 up to one constant
  // for the whole set (the marker's place on the instrument, which the bench
  // does not know: 1.5 mm on this bench). The floor is eps(theta) delta l
  // (eqs. 20-21) with the recording's delta l; the shaft-axis noise adds
  // rho sigma = 0.012 mm to t (common to all ridges, no theta error to first
  // order) and the robot's repeatability 0.03 mm per location, both well
  // inside the factor 2.
  const PoseSolver nominal(*design_);
  const double dl = recording_->ridge_noise_mm;
  ASSERT_GT(dl, 0);
  Rms nominal_theta, corrected_theta, floor_theta, floor_t;
  std::vector<double> nominal_t, corrected_t;
  for (const LocationRecording& l : recording_->validation) {
    const PoseSolver corrected(calibration_->CorrectedShape(l.where));
    for (const RidgeSample& s : l.samples) {
      const PoseSolution p = nominal.Solve(s.l), c = corrected.Solve(s.l);
      nominal_theta.Add(AngleDifference(p.theta, s.theta));
      corrected_theta.Add(AngleDifference(c.theta, s.theta));
      nominal_t.push_back(p.t - s.t);
      corrected_t.push_back(c.t - s.t);
      const ErrorFactors e = ErrorFactorsAt(*design_, s.theta);
      floor_theta.Add(e.eps_theta * dl);
      floor_t.Add(e.eps_t * dl);
    }
  }
  const auto spread = [](const std::vector<double>& v) {
    double mean = 0;
    for (double x : v) mean += x / static_cast<double>(v.size());
    Rms r;
    for (double x : v) r.Add(x - mean);
    return r.Value();
  };
  RecordProperty("noisy_nominal_theta_rms_rad", std::to_string(nominal_theta.Value()));
  RecordProperty("noisy_method1_theta_rms_rad", std::to_string(corrected_theta.Value()));
  RecordProperty("noisy_nominal_t_rms_mm", std::to_string(spread(nominal_t)));
  RecordProperty("noisy_method1_t_rms_mm", std::to_string(spread(corrected_t)));
  RecordProperty("floor_theta_rad", std::to_string(floor_theta.Value()));
  RecordProperty("floor_t_mm", std::to_string(floor_t.Value()));
  EXPECT_LE(corrected_theta.Value(), 2 * floor_theta.Value());
  EXPECT_LE(spread(corrected_t), 2 * floor_t.Value());
  // And the correction shows through the noise.
  EXPECT_GT(nominal_theta.Value(), 1.3 * corrected_theta.Value());
}

}  // namespace
}  // namespace calbench
