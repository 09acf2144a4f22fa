#include "libcal/marker/shape_calibration.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <numbers>
#include <random>

#include "libcal/marker/design_analysis.h"
#include "libcal/marker/pose_solve.h"
#include "rigs/marker/marker_twin.h"
#include "rigs/marker/shaft_placement.h"
#include "tests/libcal/marker/marker_fixtures.h"

namespace calbench {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180;
constexpr double kRidgeNoise = 0.1;  // delta l, mm (issue 12)

// The simulated marker: the twin of the simulated bench (rigs/marker), the
// design plus a smooth manufacturing error per ridge (harmonics 1-3, peak
// 0.3 mm) and a smooth acoustic shift over (x, z, phi) (peak 0.2 mm across
// the image volume); the 15 locations span the inner x in [-15, 15],
// z in [35, 65], phi in [30, 60] deg of that volume.
using SimulatedMarker = rigs::MarkerTwin;

// The paper's 15 locations: pitch 30, 45, 60 deg at five (x, z) points.
std::vector<MarkerLocation> PaperLocations() { return rigs::PaperMarkerLocations(); }

// The marker turned in place `turns` times at a location: 360 frames per
// turn (12 s a turn at 30 volumes/s), an unknown shaft offset, ridge noise
// delta l.
LocationRecording Record(const SimulatedMarker& marker, const MarkerLocation& where,
                         std::mt19937& rng, double turns = 3, int per_turn = 360) {
  std::normal_distribution<double> noise(0, kRidgeNoise);
  std::uniform_real_distribution<double> offset(-5, 5);
  const double t0 = offset(rng);
  LocationRecording r{where, {}};
  const int frames = static_cast<int>(std::lround(turns * per_turn));
  for (int k = 0; k < frames; ++k) {
    const double theta = WrapAngle(2 * kPi * (k + 0.37) / per_turn);
    Eigen::VectorXd l = marker.TrueRidges(where, theta, t0);
    for (Eigen::Index i = 0; i < l.size(); ++i) l(i) += noise(rng);
    r.samples.push_back({theta, 0, l});
  }
  return r;
}

std::vector<LocationRecording> RecordAll(const SimulatedMarker& marker,
                                         const std::vector<MarkerLocation>& where, unsigned seed = 11) {
  std::mt19937 rng(seed);
  std::vector<LocationRecording> out;
  for (const MarkerLocation& w : where) out.push_back(Record(marker, w, rng));
  return out;
}

// 20 held-out locations inside the region the 15 span.
std::vector<MarkerLocation> HeldOut() {
  std::mt19937 rng(23);
  std::uniform_real_distribution<double> x(-15, 15), z(35, 65), phi(30 * kDeg, 60 * kDeg);
  std::vector<MarkerLocation> out;
  for (int k = 0; k < 20; ++k) out.push_back({x(rng), z(rng), phi(rng)});
  return out;
}

// The RMS over the turn and the locations of the interpolated shape
// correction against the true shape error (mm).
double ShapeCorrectionRms(const ShapeCalibration& cal, const SimulatedMarker& marker,
                          const std::vector<MarkerLocation>& where) {
  double sum = 0, count = 0;
  for (const MarkerLocation& w : where) {
    const LocationCorrection c = cal.CorrectionAt(w);
    for (int k = 0; k < 90; ++k) {
      const double theta = 2 * kPi * k / 90;
      const Eigen::VectorXd e = marker.ShapeError(w, theta);
      for (int i = 0; i < e.size(); ++i) sum += std::pow(c.ridges[static_cast<std::size_t>(i)].Value(theta) - e(i), 2);
      count += static_cast<double>(e.size());
    }
  }
  return std::sqrt(sum / count);
}

struct PoseErrors {
  double theta_rms = 0, t_rms = 0;
};

class Accumulator {
 public:
  void Add(const PoseSolution& p, double theta, double t) {
    theta2_ += std::pow(AngleDifference(p.theta, theta), 2);
    t2_ += std::pow(p.t - t, 2);
    count_ += 1;
  }
  PoseErrors Rms() const { return {std::sqrt(theta2_ / count_), std::sqrt(t2_ / count_)}; }

 private:
  double theta2_ = 0, t2_ = 0, count_ = 0;
};

class ShapeCalibrationTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    design_ = new MarkerShape(testing::LoadMarker("stoll2012-example2"));
    marker_ = new SimulatedMarker(*design_);
    calibration_ = new ShapeCalibration(ShapeCalibration::Fit(*design_, RecordAll(*marker_, PaperLocations())));
  }
  static void TearDownTestSuite() {
    delete calibration_;
    delete marker_;
    delete design_;
  }
  static MarkerShape* design_;
  static SimulatedMarker* marker_;
  static ShapeCalibration* calibration_;
};
MarkerShape* ShapeCalibrationTest::design_ = nullptr;
SimulatedMarker* ShapeCalibrationTest::marker_ = nullptr;
ShapeCalibration* ShapeCalibrationTest::calibration_ = nullptr;

// Poses at the held-out locations solved with the nominal shape, with the
// method-1 corrected shape and with the method-2 corrected nominal solve;
// noise = 0 gives the systematic errors alone.
struct HeldOutResult {
  Accumulator nominal, method1, method2;
  double floor_theta2 = 0, floor_t2 = 0, count = 0;
};
HeldOutResult SolveHeldOut(const MarkerShape& design, const SimulatedMarker& marker, const ShapeCalibration& cal,
                           double noise_sigma, const std::vector<MarkerLocation>& where = HeldOut()) {
  std::mt19937 rng(31);
  std::uniform_real_distribution<double> theta(0, 2 * kPi), t(-5, 5);
  std::normal_distribution<double> noise(0, 1);
  const PoseSolver nominal(design);
  HeldOutResult out;
  for (const MarkerLocation& w : where) {
    const PoseSolver corrected(cal.CorrectedShape(w));
    for (int k = 0; k < 25; ++k) {
      const double th = theta(rng), tt = t(rng);
      Eigen::VectorXd l = marker.TrueRidges(w, th, tt);
      for (Eigen::Index i = 0; i < l.size(); ++i) l(i) += noise_sigma * noise(rng);
      const PoseSolution p = nominal.Solve(l);
      out.nominal.Add(p, th, tt);
      out.method1.Add(corrected.Solve(l), th, tt);
      out.method2.Add(cal.CorrectPose(p, w), th, tt);
      const ErrorFactors e = ErrorFactorsAt(design, th);
      out.floor_theta2 += std::pow(e.eps_theta * kRidgeNoise, 2);
      out.floor_t2 += std::pow(e.eps_t * kRidgeNoise, 2);
      out.count += 1;
    }
  }
  return out;
}

TEST_F(ShapeCalibrationTest, CorrectionRemovesTheSystematicErrorAtHeldOutLocations) {
  // Noiseless held-out ridges: only the shape error remains, so the nominal
  // shape's errors are the systematic ones the calibration must remove.
  const HeldOutResult r = SolveHeldOut(*design_, *marker_, *calibration_, 0);
  const PoseErrors nominal = r.nominal.Rms(), m1 = r.method1.Rms(), m2 = r.method2.Rms();
  const double floor_theta = std::sqrt(r.floor_theta2 / r.count), floor_t = std::sqrt(r.floor_t2 / r.count);
  RecordProperty("nominal_theta_rms_rad", std::to_string(nominal.theta_rms));
  RecordProperty("nominal_t_rms_mm", std::to_string(nominal.t_rms));
  RecordProperty("method1_theta_rms_rad", std::to_string(m1.theta_rms));
  RecordProperty("method1_t_rms_mm", std::to_string(m1.t_rms));
  RecordProperty("method2_theta_rms_rad", std::to_string(m2.theta_rms));
  RecordProperty("method2_t_rms_mm", std::to_string(m2.t_rms));
  // The simulated errors are large against the noise floor (else the test
  // could not tell a correction from none).
  EXPECT_GT(nominal.theta_rms, floor_theta);
  EXPECT_LE(m1.theta_rms, nominal.theta_rms / 5);
  EXPECT_LE(m1.t_rms, nominal.t_rms / 5);
  // Method 2 fits the errors against the noisy theta^ (errors in the
  // variable): it is weaker than method 1 (the paper's, and the one a
  // tracker uses by default): 1/5.7 here, 1/4.9 .. 1/5.9 over other seeds.
  EXPECT_LE(m2.theta_rms, nominal.theta_rms / 4);
  EXPECT_LE(m2.t_rms, nominal.t_rms / 5);
  // What is left (interpolation and fit noise) is well below one noise floor.
  EXPECT_LE(m1.theta_rms, floor_theta);
  EXPECT_LE(m1.t_rms, floor_t);
}

TEST_F(ShapeCalibrationTest, CorrectedErrorsWithNoiseAreWithinTwiceTheNoiseFloor) {
  // With ridge noise delta l the solve cannot beat eps delta l (eqs. 20-21);
  // corrected, the errors are within 2x that floor and clearly below the
// nominal shape's.
  const HeldOutResult r = SolveHeldOut(*design_, *marker_, *calibration_, kRidgeNoise);
  const double floor_theta = std::sqrt(r.floor_theta2 / r.count), floor_t = std::sqrt(r.floor_t2 / r.count);
  RecordProperty("noisy_nominal_theta_rms_rad", std::to_string(r.nominal.Rms().theta_rms));
  RecordProperty("noisy_method1_theta_rms_rad", std::to_string(r.method1.Rms().theta_rms));
  RecordProperty("noisy_method1_t_rms_mm", std::to_string(r.method1.Rms().t_rms));
  RecordProperty("noisy_method2_theta_rms_rad", std::to_string(r.method2.Rms().theta_rms));
  RecordProperty("noisy_method2_t_rms_mm", std::to_string(r.method2.Rms().t_rms));
  RecordProperty("floor_theta_rad", std::to_string(floor_theta));
  RecordProperty("floor_t_mm", std::to_string(floor_t));
  EXPECT_LE(r.method1.Rms().theta_rms, 2 * floor_theta);
  EXPECT_LE(r.method1.Rms().t_rms, 2 * floor_t);
  EXPECT_LE(r.method2.Rms().theta_rms, 2 * floor_theta);
  EXPECT_LE(r.method2.Rms().t_rms, 2 * floor_t);
  EXPECT_GT(r.nominal.Rms().theta_rms, 1.3 * r.method1.Rms().theta_rms);
}

TEST_F(ShapeCalibrationTest, WrongRidgeCombinationsAreRejectedAndCounted) {
  // A tracker's frame one ridge along (ridges 2, 3 and a speckle bump a
  // spacing beyond: l = (l2, l3, l3 + 2)) in every 6th frame, as the volume
  // bench's per-frame detection gave them. The robust fit rejects them
  // (their residuals are ~2 mm against delta l = 0.1 mm), and Gaussian
  // frames only at the cut's 1e-3; the noise it states (1.4826 MAD of the
  // kept frames' 600 residuals: ~4 % scatter, 20 % allowed) is delta l; the
  // held-out systematic error is then within 1.5x the clean recording's,
  // while least squares (robust fit off) takes them in.
  std::mt19937 rng(5);
  std::vector<LocationRecording> clean, corrupted;
  int injected = 0;
  for (const MarkerLocation& w : PaperLocations()) {
    clean.push_back(Record(*marker_, w, rng, 2, 120));
    corrupted.push_back(clean.back());
    for (std::size_t k = 0; k < corrupted.back().samples.size(); k += 6) {
      Eigen::VectorXd& l = corrupted.back().samples[k].l;
      l = Eigen::Vector3d(l(1), l(2), l(2) + 2);
      ++injected;
    }
  }
  ShapeCalibrationOptions least_squares;
  least_squares.robust_order = -1;
  const ShapeCalibration reference = ShapeCalibration::Fit(*design_, clean);
  const ShapeCalibration robust = ShapeCalibration::Fit(*design_, corrupted);
  const ShapeCalibration plain = ShapeCalibration::Fit(*design_, corrupted, least_squares);
  int rejected = 0;
  for (const LocationCorrection& c : robust.corrections()) {
    EXPECT_EQ(c.frames, 240);
    EXPECT_NEAR(c.ridge_noise_mm, kRidgeNoise, 0.2 * kRidgeNoise);
    rejected += c.rejected_frames;
  }
  EXPECT_GE(rejected, injected);
  EXPECT_LE(rejected, injected + 15 * 240 / 100);
  const double reference_theta = SolveHeldOut(*design_, *marker_, reference, 0).method1.Rms().theta_rms;
  const double robust_theta = SolveHeldOut(*design_, *marker_, robust, 0).method1.Rms().theta_rms;
  const double plain_theta = SolveHeldOut(*design_, *marker_, plain, 0).method1.Rms().theta_rms;
  RecordProperty("rejected", rejected);
  RecordProperty("injected", injected);
  RecordProperty("systematic_theta_rad", std::to_string(reference_theta) + " clean, " + std::to_string(robust_theta) +
                                             " robust, " + std::to_string(plain_theta) + " least squares");
  EXPECT_LE(robust_theta, 1.5 * reference_theta);
  EXPECT_GT(plain_theta, 3 * reference_theta);
}

TEST_F(ShapeCalibrationTest, CrossValidationPicksTheErrorsOrderNotTheMaximum) {
  // The simulated errors have harmonics up to 3; the noise would let a
  // larger order fit it, which the one-standard-error rule refuses.
  std::string orders;
  for (const LocationCorrection& c : calibration_->corrections()) orders += std::to_string(c.order) + " ";
  RecordProperty("orders", orders);
  for (const LocationCorrection& c : calibration_->corrections()) {
    EXPECT_GE(c.order, 3);
    EXPECT_LE(c.order, 5);
    EXPECT_LT(c.order, ShapeCalibrationOptions{}.max_order);
    // The CV residual is the ridge noise: the shape error is all fitted.
    EXPECT_NEAR(c.cv_rms, kRidgeNoise, 0.15 * kRidgeNoise);
  }
}

TEST_F(ShapeCalibrationTest, InterpolationErrorGrowsOutsideTheRegionTheLocationsSpan) {
  // Eq. (38) is a weighted mean, so outside the 15 it cannot follow the
  // field's trend: held-out points in the rest of the image volume (x in
  // [-25, 25], z in [20, 80] mm, phi in [20, 70] deg, outside the inner box).
  std::mt19937 rng(41);
  std::uniform_real_distribution<double> x(-25, 25), z(20, 80), phi(20 * kDeg, 70 * kDeg);
  std::vector<MarkerLocation> outside;
  while (outside.size() < 20) {
    const MarkerLocation w{x(rng), z(rng), phi(rng)};
    if (std::abs(w.x) > 15 || std::abs(w.z - 50) > 15 || std::abs(w.phi - 45 * kDeg) > 15 * kDeg) outside.push_back(w);
  }
  const double inside_rms = ShapeCorrectionRms(*calibration_, *marker_, HeldOut());
  const double outside_rms = ShapeCorrectionRms(*calibration_, *marker_, outside);
  RecordProperty("inside_shape_rms_mm", std::to_string(inside_rms));
  RecordProperty("outside_shape_rms_mm", std::to_string(outside_rms));
  EXPECT_GT(outside_rms, 1.3 * inside_rms);
}

TEST_F(ShapeCalibrationTest, DefaultWeightIsNearTheBestOnTheSimulatedMarker) {
  // The held-out RMS of the interpolated shape correction against the true
  // shape error, for a sweep of w: the default is within 2 % of the best.
  // The affine trend (CorrectionAt) carries the smooth acoustic shift, so the
  // weight only shapes the small remainder: the whole sweep spans 1.8 %
  // (without the trend it spanned 4 % with its minimum at 40 mm/rad, the
  // default, which keeps the two terms of d_m commensurate).
  const auto error = [&](double w) {
    return ShapeCorrectionRms(ShapeCalibration(calibration_->nominal(), calibration_->corrections(), w), *marker_,
                              HeldOut());
  };
  double best = std::numeric_limits<double>::infinity();
  for (double w : {1.0, 2.0, 5.0, 10.0, 20.0, 40.0, 80.0, 160.0}) {
    const double e = error(w);
    RecordProperty("heldout_rms_mm_w" + std::to_string(static_cast<int>(w)), std::to_string(e));
    best = std::min(best, e);
  }
  EXPECT_LE(error(ShapeCalibrationOptions{}.mm_per_radian), 1.02 * best);
}

TEST(ShapeCalibrationDiscontinuous, MethodOneCorrectsAPiecewiseDesignWithJumps) {
  // Example 3 (straight segments, jumps between them): the smooth correction
  // is added on every piece, so the jumps stay and the systematic error
  // still goes (5 held-out locations, noiseless, to keep it cheap).
  const MarkerShape design = testing::LoadMarker("stoll2012-example3");
  const SimulatedMarker marker(design);
  const ShapeCalibration cal = ShapeCalibration::Fit(design, RecordAll(marker, PaperLocations()));
  std::vector<MarkerLocation> where = HeldOut();
  where.resize(5);
  const HeldOutResult r = SolveHeldOut(design, marker, cal, 0, where);
  RecordProperty("example3_nominal_theta_rms_rad", std::to_string(r.nominal.Rms().theta_rms));
  RecordProperty("example3_method1_theta_rms_rad", std::to_string(r.method1.Rms().theta_rms));
  RecordProperty("example3_method1_t_rms_mm", std::to_string(r.method1.Rms().t_rms));
  RecordProperty("example3_method2_theta_rms_rad", std::to_string(r.method2.Rms().theta_rms));
  EXPECT_LE(r.method1.Rms().theta_rms, r.nominal.Rms().theta_rms / 5);
  EXPECT_LE(r.method1.Rms().t_rms, r.nominal.Rms().t_rms / 5);
  EXPECT_LE(r.method2.Rms().theta_rms, r.nominal.Rms().theta_rms / 4);  // as for Example 2
  EXPECT_EQ(cal.CorrectedShape(where[0]).Discontinuities().size(), design.Discontinuities().size());
}

// Eq. (38) as the paper writes it, by hand:
// c = sum c_m / d_m / sum 1 / d_m, d_m = w |phi - phi_m| + ||(x, z) - (x, z)_m||.
TEST(ShapeCalibrationInterpolation, InverseDistanceAloneIsEquationThirtyEightAsWritten) {
  const MarkerShape design = testing::LoadMarker("stoll2012-example2");
  const MarkerLocation where[5] = {{0, 50, 0.5}, {10, 50, 0.5}, {0, 60, 0.5}, {0, 50, 1.0}, {10, 60, 1.0}};
  std::vector<LocationCorrection> corrections;
  for (int m = 0; m < 5; ++m) {
    LocationCorrection c;
    c.where = where[m];
    for (int i = 0; i < 3; ++i) c.ridges.push_back(RidgeCurve{{0.01 * (m + 1) * (i - 1) + 0.02 * (m == 4)}, {}, {}});
    corrections.push_back(c);
  }
  const double w = 7;
  const ShapeCalibration cal(design, corrections, w, ShapeInterpolation::kInverseDistance);
  const MarkerLocation q{3, 54, 0.6};
  double num = 0, den = 0;
  for (int m = 0; m < 5; ++m) {
    const double d = w * std::abs(q.phi - where[m].phi) + std::hypot(q.x - where[m].x, q.z - where[m].z);
    num += corrections[m].ridges[2].poly[0] / d;
    den += 1 / d;
  }
  EXPECT_NEAR(cal.CorrectionAt(q).ridges[2].poly[0], num / den, 1e-15);
  EXPECT_EQ(cal.CorrectionAt(where[3]).ridges[2].poly, corrections[3].ridges[2].poly);
}

TEST(ShapeCalibrationInterpolation, EquationThirtyEightIsExactAtACalibrationLocationAndWeightsByInverseDistance) {
  const auto Affine = [](const MarkerLocation& p) { return 0.01 * (p.x / 10 + 2 * (p.z - 50) / 10 + 3 * (p.phi - 0.5) / 0.5); };
  const MarkerShape design = testing::LoadMarker("stoll2012-example2");
  std::vector<LocationCorrection> corrections;
  const MarkerLocation where[5] = {{0, 50, 0.5}, {10, 50, 0.5}, {0, 60, 0.5}, {0, 50, 1.0}, {10, 60, 1.0}};
  for (int m = 0; m < 5; ++m) {
    LocationCorrection c;
    c.where = where[m];
    for (int i = 0; i < 3; ++i) {
      c.ridges.push_back(RidgeCurve{{0.01 * (m + 1) * (i - 1) + 0.02 * (m == 4)}, {0.02 * m}, {-0.03 * i}});
    }
    c.theta_error = RidgeCurve{{0.001 * m}, {0.002}, {}};
    c.t_error = RidgeCurve{{0}, {}, {Affine(where[m])}};
    corrections.push_back(c);
  }
  const double w = 7;
  const ShapeCalibration cal(design, corrections, w);
  for (int m = 0; m < 5; ++m) {
    const LocationCorrection c = cal.CorrectionAt(where[m]);
    for (int i = 0; i < 3; ++i) {
      EXPECT_EQ(c.ridges[i].poly, corrections[m].ridges[i].poly);
      EXPECT_EQ(c.ridges[i].cos, corrections[m].ridges[i].cos);
      EXPECT_EQ(c.ridges[i].sin, corrections[m].ridges[i].sin);
    }
    EXPECT_EQ(c.t_error.sin, corrections[m].t_error.sin);
  }
  // Elsewhere, by hand: the affine least-squares trend over (x, z, w phi)
  // plus eq. (38) of the remainders, d_m = w |phi - phi_m| + ||(x, z) - (x, z)_m||.
  Eigen::MatrixXd a(5, 4);
  Eigen::VectorXd v(5);
  for (int m = 0; m < 5; ++m) {
    a.row(m) << 1, where[m].x, where[m].z, w * where[m].phi;
    v(m) = corrections[m].ridges[2].poly[0];
  }
  const Eigen::Vector4d trend = a.colPivHouseholderQr().solve(v);
  const Eigen::VectorXd remainder = v - a * trend;
  const MarkerLocation q{3, 54, 0.6};
  double num = 0, den = 0;
  for (int m = 0; m < 5; ++m) {
    const double d = w * std::abs(q.phi - where[m].phi) + std::hypot(q.x - where[m].x, q.z - where[m].z);
    num += remainder(m) / d;
    den += 1 / d;
  }
  const double expected = Eigen::RowVector4d(1, q.x, q.z, w * q.phi).dot(trend) + num / den;
  EXPECT_NEAR(cal.CorrectionAt(q).ridges[2].poly[0], expected, 1e-15);
  // A correction affine over the locations is reproduced anywhere (the
  // weighted mean of eq. (38) alone would flatten it).
  const MarkerLocation far{-20, 30, 1.4};
  EXPECT_NEAR(cal.CorrectionAt(far).t_error.sin[0], Affine(far), 1e-14);
}

TEST(ShapeCalibrationShape, ACorrectionOfADiscontinuousDesignKeepsItsJumps) {
  const MarkerShape design = testing::LoadMarker("stoll2012-example3");
  std::vector<RidgeCurve> correction;
  for (int i = 0; i < design.ridges(); ++i) correction.push_back(RidgeCurve{{0.05 * i}, {0.1}, {0.0, -0.05 * i}});
  const MarkerShape corrected = AddShapeCorrection(design, correction, "corrected");
  ASSERT_FALSE(design.Discontinuities().empty());
  const std::vector<double> jumps = design.Discontinuities(), kept = corrected.Discontinuities();
  ASSERT_EQ(kept.size(), jumps.size());
  for (std::size_t k = 0; k < jumps.size(); ++k) EXPECT_NEAR(kept[k], jumps[k], 1e-12);
  for (double theta : {0.1, 1.7, 3.0, 5.5}) {
    for (int i = 0; i < design.ridges(); ++i) {
      EXPECT_NEAR(corrected.Value(theta)(i) - design.Value(theta)(i), correction[i].Value(theta), 1e-12);
    }
  }
}

// Bad input, on four locations (enough to span) of a quickly recorded set.
class ShapeCalibrationBadInput : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::vector<MarkerLocation> all = PaperLocations();
    where_ = {all[0], all[1], all[2], all[13]};
    recordings_ = RecordAll(marker_, where_);
  }
  // Fit must throw naming `location` and containing `text`.
  void ExpectError(int location, const std::string& text) {
    try {
      ShapeCalibration::Fit(design_, recordings_);
      ADD_FAILURE() << "no error for " << text;
    } catch (const ShapeCalibrationError& e) {
      EXPECT_EQ(e.location(), location) << e.what();
      EXPECT_NE(std::string(e.what()).find(text), std::string::npos) << e.what();
      if (location >= 0) {
        EXPECT_NE(std::string(e.what()).find("location " + std::to_string(location)), std::string::npos);
      }
    }
  }
  MarkerShape design_ = testing::LoadMarker("stoll2012-example2");
  SimulatedMarker marker_{design_};
  std::vector<MarkerLocation> where_;
  std::vector<LocationRecording> recordings_;
};

TEST_F(ShapeCalibrationBadInput, GoodSetFits) { EXPECT_EQ(ShapeCalibration::Fit(design_, recordings_).corrections().size(), 4u); }

TEST_F(ShapeCalibrationBadInput, LessThanOneTurn) {
  std::mt19937 rng(5);
  recordings_[2] = Record(marker_, where_[2], rng, 0.8);
  ExpectError(2, "the encoder covers 0.8 turn(s)");
}

TEST_F(ShapeCalibrationBadInput, OneToTwoTurnsIsAcceptedWithSampleFolds) {
  std::mt19937 rng(5);
  recordings_[2] = Record(marker_, where_[2], rng, 1.5);
  EXPECT_NO_THROW(ShapeCalibration::Fit(design_, recordings_));
}

TEST_F(ShapeCalibrationBadInput, FewerRidgesThanTheShape) {
  recordings_[1].samples[17].l.conservativeResize(2);
  ExpectError(1, "sample 17 has 2 ridge positions");
}

TEST_F(ShapeCalibrationBadInput, ARidgeWithTooFewDetections) {
  for (std::size_t j = 0; j < recordings_[3].samples.size(); ++j) {
    if (j % 40 != 0) recordings_[3].samples[j].l(1) = std::nan("");
  }
  ExpectError(3, "ridge 1 is detected in only 27 of 1080");
}

TEST_F(ShapeCalibrationBadInput, DuplicateLocation) {
  recordings_[3].where = recordings_[1].where;
  ExpectError(3, "duplicates location 1");
}

TEST_F(ShapeCalibrationBadInput, TooFewLocationsToInterpolate) {
  recordings_.pop_back();
  ExpectError(-1, "3 calibration location(s) do not span");
}

TEST_F(ShapeCalibrationBadInput, LocationsInOnePlane) {
  // Four locations all at one pitch: nothing tells the pitch dependence.
  for (LocationRecording& r : recordings_) r.where.phi = 45 * kDeg;
  recordings_[3].where.x = 5;
  ExpectError(-1, "4 calibration location(s) do not span");
}


}  // namespace
}  // namespace calbench

namespace calbench {
namespace {

// The ridges' shift along the shaft that changes smoothly over the image
// volume (the volume bench's imaging: ~+0.1 mm at 35 mm depth to +0.4 mm at
// 57 mm), common to every ridge and constant over theta: within +-0.2 mm
// over the locations.
double ShiftAlongShaft(const MarkerLocation& w) { return 0.01 * (w.z - 50) + 0.004 * w.x; }

// Held-out t error about its mean over all frames (one unknown offset: the
// marker's place on the shaft), method 1, noiseless frames.
double HeldOutTSpread(const ShapeCalibration& cal, const SimulatedMarker& marker, double t0) {
  std::vector<double> e;
  for (const MarkerLocation& w : HeldOut()) {
    const PoseSolver corrected(cal.CorrectedShape(w));
    for (int k = 0; k < 24; ++k) {
      const double theta = 2 * kPi * (k + 0.5) / 24;
      e.push_back(corrected.Solve(marker.TrueRidges(w, theta, t0).array() + ShiftAlongShaft(w)).t - t0);
    }
  }
  double mean = 0, sum2 = 0;
  for (double x : e) mean += x / static_cast<double>(e.size());
  for (double x : e) sum2 += (x - mean) * (x - mean);
  return std::sqrt(sum2 / static_cast<double>(e.size()));
}

TEST(ShapeCalibrationSharedOffset, ALocationDependentShiftAlongTheShaftIsCorrectedWhenTheLocationsShareOneOffset) {
  // The marker at one place on the shaft (t0) for all 15 locations, 2 turns
  // of 90 frames, ridge noise 0.1 mm, the ridges shifted along the shaft by
  // ShiftAlongShaft. Each location's own offset unknown (the default): the
  // shift's spread over the held-out locations (~0.1 mm) stays in t. One
  // offset shared: the shift is affine over the locations, so the trend
  // carries it; what is left is the systematic error after correction and
  // the noise through the fit (0.1 mm / sqrt(180) per coefficient): under
  // 0.03 mm.
  const MarkerShape design = testing::LoadMarker("stoll2012-example2");
  const SimulatedMarker marker(design);
  const double t0 = 1.5;
  std::mt19937 rng(5);
  std::normal_distribution<double> noise(0, kRidgeNoise);
  std::vector<LocationRecording> recordings;
  for (const MarkerLocation& w : PaperLocations()) {
    LocationRecording r{w, {}};
    for (int k = 0; k < 180; ++k) {
      const double theta = WrapAngle(2 * kPi * (k + 0.37) / 90);
      Eigen::VectorXd l = marker.TrueRidges(w, theta, t0).array() + ShiftAlongShaft(w);
      for (Eigen::Index i = 0; i < l.size(); ++i) l(i) += noise(rng);
      r.samples.push_back({theta, 0, l});
    }
    recordings.push_back(std::move(r));
  }
  ShapeCalibrationOptions shared;
  shared.shared_shaft_offset = true;
  const double own = HeldOutTSpread(ShapeCalibration::Fit(design, recordings), marker, t0);
  const double one = HeldOutTSpread(ShapeCalibration::Fit(design, recordings, shared), marker, t0);
  RecordProperty("t_spread_own_offsets_mm", std::to_string(own));
  RecordProperty("t_spread_shared_offset_mm", std::to_string(one));
  EXPECT_GT(own, 0.06);
  EXPECT_LT(one, 0.03);
}

}  // namespace
}  // namespace calbench
