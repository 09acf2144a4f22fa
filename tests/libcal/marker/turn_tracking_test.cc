// TrackTurn (libcal/marker/turn_tracking.h) on a turn of small synthetic
// volumes (synthetic_shaft_volume.h: exact truth, cheap): the turn's axis
// and ridges against the truth, a volume that cannot be read and one
// showing another roll than the encoder's named per frame and kept out of
// the recording, and a turn without a shaft refused with the reason.
#include "libcal/marker/turn_tracking.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "tests/libcal/marker/marker_fixtures.h"
#include "tests/libcal/marker/synthetic_shaft_volume.h"

namespace calbench {
namespace {

using testing::MakeShaftVolume;
using testing::SyntheticShaft;

constexpr double kPi = std::numbers::pi;
constexpr int kFrames = 30;                // 1.25 turns
constexpr double kStep = 2 * kPi / 24;     // roll per frame
constexpr double kMount = 0.3;             // the marker's roll at encoder 0
constexpr double kT = -4;                  // the marker's place on the shaft from its point (mm)

double TrueRoll(int k) { return WrapAngle(kMount + 0.5 + k * kStep); }

Volume Render(const MarkerShape& shape, double theta, unsigned seed) {
  SyntheticShaft shaft;
  const Eigen::VectorXd f = shape.Value(theta);
  for (int i = 0; i < f.size(); ++i) shaft.ridge_s.push_back(f(i) + kT);
  shaft.seed = seed;
  return MakeShaftVolume(shaft);
}

std::vector<TurnReading> Readings() {
  std::vector<TurnReading> r;
  for (int k = 0; k < kFrames; ++k) r.push_back({0.05 * k, 0.5 + k * kStep, 0});
  return r;
}

TurnTrackingOptions Options() {
  TurnTrackingOptions o;
  o.tracker.detection.surface_radius_mm = SyntheticShaft{}.radius;
  return o;
}

class TurnTrackingTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    shape_ = new MarkerShape(testing::LoadMarker("stoll2012-example2"));
    solver_ = new PoseSolver(*shape_);
    volumes_ = new std::vector<Volume>;
    for (int k = 0; k < kFrames; ++k) volumes_->push_back(Render(*shape_, TrueRoll(k), 100 + unsigned(k)));
  }
  static void TearDownTestSuite() {
    delete volumes_;
    delete solver_;
    delete shape_;
  }
  static MarkerShape* shape_;
  static PoseSolver* solver_;
  static std::vector<Volume>* volumes_;
};
MarkerShape* TurnTrackingTest::shape_ = nullptr;
PoseSolver* TurnTrackingTest::solver_ = nullptr;
std::vector<Volume>* TurnTrackingTest::volumes_ = nullptr;

// The synthetic ridge echo is located to ~0.1 mm (marker_tracker_test), so
// l scatters by ~0.1 mm per ridge about f(theta) + t: 0.25 mm RMS allows
// 2.5 sigma. The axis: each segmentation within ~2 deg after its PCA, the
// refined mean of the turn's frames within 1 deg. l is compared up to one
// constant, the location's offset along the shaft (the synthetic shaft is
// nearly parallel to y = 0, so its crossing moves mm with a tenth of a mm
// of axis offset; the shape calibration removes that constant).
TEST_F(TurnTrackingTest, TheTurnsAxisAndRidgesAgainstTheTruth) {
  const std::vector<TurnReading> readings = Readings();
  const TurnTrack track = TrackTurn(*solver_, {1, 2, 0.5}, readings,
                                    [&](std::size_t k) { return (*volumes_)[k]; }, {}, Options());
  ASSERT_TRUE(track.ok()) << track.reason;
  EXPECT_EQ(track.recording.where.x, 1);
  ASSERT_EQ(track.recording.samples.size(), std::size_t(kFrames));
  EXPECT_GE(track.axis_frames, kFrames / Options().axis_stride - 1);
  const Eigen::Vector3d truth = SyntheticShaft{}.direction.normalized();
  EXPECT_LT(std::acos(std::min(1.0, track.axis.z_axis().dot(truth))), 1 * kPi / 180);

  Eigen::VectorXd offset = Eigen::VectorXd::Zero(3);
  int used = 0;
  for (int k = 0; k < kFrames; ++k) {
    const RidgeSample& s = track.recording.samples[std::size_t(k)];
    EXPECT_EQ(s.theta, readings[std::size_t(k)].encoder_theta);
    if (!s.l.allFinite()) continue;
    EXPECT_EQ(track.frames[std::size_t(k)].status == TurnFrameStatus::kUsed ||
                  track.frames[std::size_t(k)].status == TurnFrameStatus::kPartial,
              true);
    offset += s.l - (shape_->Value(TrueRoll(k)).array() + kT).matrix();
    ++used;
  }
  // The turn's anchor confirms the track from its first frame (none is
  // tentative, as a free-hand track's first two are); the clean volumes
  // give every frame, but for a miss or two.
  EXPECT_GE(used, kFrames - 2);
  EXPECT_EQ(track.Count(TurnFrameStatus::kJump), 0);
  offset /= used;
  EXPECT_LT(std::abs(offset.mean()), 10) << "the crossing of y = 0";
  double sum2 = 0;
  for (int k = 0; k < kFrames; ++k) {
    const RidgeSample& s = track.recording.samples[std::size_t(k)];
    if (!s.l.allFinite()) continue;
    sum2 += (s.l - (shape_->Value(TrueRoll(k)).array() + kT).matrix() -
             Eigen::VectorXd::Constant(3, offset.mean()))
                .squaredNorm() /
            3;
  }
  RecordProperty("used", used);
  RecordProperty("l_rms_mm", std::to_string(std::sqrt(sum2 / used)));
  RecordProperty("axis_deg", std::to_string(std::acos(std::min(1.0, track.axis.z_axis().dot(truth))) * 180 / kPi));
  EXPECT_LT(std::sqrt(sum2 / used), 0.25);
}

TEST_F(TurnTrackingTest, AnUnreadableVolumeAndAWrongRollAreNamedAndLeftOut) {
  // Frame 7 cannot be read; frame 12 shows the marker half a turn from
  // where the encoder says (what a combination one spacing off, or another
  // instrument, looks like to the track): both named, neither recorded as
  // a measurement, the turn goes on.
  const Volume wrong = Render(*shape_, WrapAngle(TrueRoll(12) + kPi), 112);
  const TurnTrack track = TrackTurn(
      *solver_, {0, 0, 0}, Readings(),
      [&](std::size_t k) -> Volume {
        if (k == 7) throw std::runtime_error("volume-007.mha: truncated");
        return k == 12 ? wrong : (*volumes_)[k];
      },
      {}, Options());
  ASSERT_TRUE(track.ok()) << track.reason;
  EXPECT_EQ(track.frames[7].status, TurnFrameStatus::kUnreadable);
  EXPECT_NE(track.frames[7].detail.find("volume-007.mha: truncated"), std::string::npos) << track.frames[7].detail;
  EXPECT_FALSE(track.recording.samples[7].l.array().isFinite().any());
  EXPECT_TRUE(track.frames[12].status == TurnFrameStatus::kJump || track.frames[12].status == TurnFrameStatus::kPartial)
      << ToString(track.frames[12].status) << ": " << track.frames[12].detail;
  EXPECT_FALSE(track.recording.samples[12].l.allFinite());
  EXPECT_EQ(track.frames[13].status, TurnFrameStatus::kUsed) << track.frames[13].detail;
  RecordProperty("frame12", ToString(track.frames[12].status));
}

TEST_F(TurnTrackingTest, ATurnWithoutAShaftHasNoTrackAndBadReadingsAreRefused) {
  const Volume empty = Volume::Zeros({100, 56, 120}, {0.301, 0.386, 0.314}, {-15, -10.6, 8});
  const TurnTrack track = TrackTurn(*solver_, {0, 0, 0}, Readings(), [&](std::size_t) { return empty; }, {}, Options());
  EXPECT_FALSE(track.ok());
  EXPECT_NE(track.reason.find("no shaft axis"), std::string::npos) << track.reason;
  EXPECT_FALSE(track.recording.samples[0].l.array().isFinite().any());

  const auto read = [&](std::size_t k) { return (*volumes_)[k]; };
  EXPECT_THROW(TrackTurn(*solver_, {0, 0, 0}, {}, read, {}, Options()), std::invalid_argument);
  std::vector<TurnReading> backwards = Readings();
  backwards[3].time_s = backwards[2].time_s;
  EXPECT_THROW(TrackTurn(*solver_, {0, 0, 0}, backwards, read, {}, Options()), std::invalid_argument);
}

}  // namespace
}  // namespace calbench
