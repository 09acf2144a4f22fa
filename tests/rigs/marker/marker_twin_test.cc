#include "rigs/marker/marker_twin.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "rigs/marker/shaft_placement.h"

namespace calbench::rigs {
namespace {

using ::testing::AllOf;
using ::testing::HasSubstr;
constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180;

MarkerShape Design() {
  return ReadMarkerShapeFile(std::string(CALBENCH_FIXTURES_DIR) + "/markers/stoll2012-example2.json");
}

TEST(MarkerTwin, TrueShapeIsTheDesignPlusTheManufacturingErrorOfTheStatedPeak) {
  const MarkerShape design = Design();
  const MarkerTwin twin(design);
  double peak = 0;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(design.ridges());
  for (int k = 0; k < 720; ++k) {
    const double theta = 2 * kPi * k / 720;
    const Eigen::VectorXd e = twin.TrueShape().Value(theta) - design.Value(theta);
    for (int i = 0; i < e.size(); ++i) {
      EXPECT_NEAR(e(i), twin.ManufacturingError()[static_cast<std::size_t>(i)].Value(theta), 1e-12);
    }
    peak = std::max(peak, e.cwiseAbs().maxCoeff());
    mean += e / 720;
  }
  EXPECT_NEAR(peak, 0.3, 1e-9);
  // Nothing common to all ridges and constant over theta (that is the
  // marker's place on the shaft, not its shape).
  EXPECT_NEAR(mean.mean(), 0, 1e-12);
}

TEST(MarkerTwin, AcousticShiftPeaksAtTheStatedValueAtTheVolumesCornerAndIsSmoothInside) {
  const MarkerTwin twin(Design());
  double peak_corner = 0, peak_centre = 0;
  for (int k = 0; k < 720; ++k) {
    const double theta = 2 * kPi * k / 720;
    peak_corner = std::max(peak_corner, twin.AcousticShift({25, 80, 70 * kDeg}, theta).cwiseAbs().maxCoeff());
    peak_centre = std::max(peak_centre, twin.AcousticShift({0, 50, 45 * kDeg}, theta).cwiseAbs().maxCoeff());
  }
  // The field is largest at that corner, 0.75 + 0.25 cos(1/2) = 0.97 (and
  // within [-1, 1] over the volume): the shift's peak is the stated 0.2 mm
  // times that.
  const double corner = MarkerTwin::AcousticField({25, 80, 70 * kDeg});
  EXPECT_NEAR(corner, 0.75 + 0.25 * std::cos(0.5), 1e-12);
  EXPECT_NEAR(peak_corner, 0.2 * corner, 1e-9);
  EXPECT_NEAR(peak_centre, 0, 1e-12);   // and 0 at the centre
  const MarkerLocation a{3, 52, 44 * kDeg}, b{3.1, 52, 44 * kDeg};
  EXPECT_LT((twin.ShapeError(a, 1.0) - twin.ShapeError(b, 1.0)).cwiseAbs().maxCoeff(), 0.002);
  EXPECT_EQ(twin.TrueRidges(a, 1.0, 2.5), twin.TrueShape().Value(1.0) + twin.AcousticShift(a, 1.0) +
                                              Eigen::VectorXd::Constant(3, 2.5));
}

TEST(MarkerTwin, SeedsDrawDifferentMarkers) {
  const MarkerTwin a(Design(), {.seed = 7}), b(Design(), {.seed = 8});
  EXPECT_GT((a.TrueShape().Value(1.0) - b.TrueShape().Value(1.0)).cwiseAbs().maxCoeff(), 0.01);
  EXPECT_THROW(MarkerTwin(Design(), {.manufacturing_peak_mm = -1}), std::invalid_argument);
}

TEST(SimRidgeSource, RidgeAndShaftAxisNoiseHaveTheModelsStatisticsAndAreKeyed) {
  const auto twin = std::make_shared<const MarkerTwin>(Design());
  SimRidgeSource source("ridge_volume", twin, {.ridge_noise_mm = 0.1, .axis_noise_rad = 0.05, .seed = 3});
  source.configure();
  source.activate();
  const MarkerLocation w{5, 45, 40 * kDeg};
  // Per frame: the mean over the 3 ridges carries the common axis term
  // rho d_r (sigma 1.2 * 0.05 = 0.06 mm) plus noise 0.1 / sqrt(3); the
  // deviations from that mean carry the ridge noise alone.
  double common2 = 0, own2 = 0;
  const int frames = 4000;
  for (int k = 0; k < frames; ++k) {
    const Eigen::VectorXd e = source.Observe(w, 1.0, 0, static_cast<uint64_t>(k)).l - twin->TrueRidges(w, 1.0, 0);
    common2 += e.mean() * e.mean();
    own2 += (e.array() - e.mean()).square().sum() / 2;  // n - 1 degrees of freedom
  }
  // Standard errors of these variance estimates: ~2.2 % (4000 frames).
  EXPECT_NEAR(std::sqrt(common2 / frames), std::sqrt(0.06 * 0.06 + 0.01 / 3), 0.05 * 0.0808);
  EXPECT_NEAR(std::sqrt(own2 / frames), 0.1, 0.05 * 0.1);
  // The same key, the same frame: a resumed run sees the same noise.
  EXPECT_EQ(source.Observe(w, 2.0, 1, 77).l, source.Observe(w, 2.0, 1, 77).l);
  EXPECT_NE(source.Observe(w, 2.0, 1, 77).l, source.Observe(w, 2.0, 1, 78).l);
}

TEST(SimRidgeSource, AnAbsentOrSilentSourceIsNamed) {
  const auto twin = std::make_shared<const MarkerTwin>(Design());
  SimRidgeSource absent("ridge_volume", twin, {.absent = true});
  try {
    absent.configure();
    ADD_FAILURE() << "no error";
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("ridge_volume"), HasSubstr("not found")));
  }
  SimRidgeSource silent("ridge_volume", twin, {.stop_answering_after = 2});
  silent.configure();
  silent.activate();
  silent.Observe({}, 0, 0, 0);
  silent.Observe({}, 0, 0, 1);
  try {
    silent.Observe({}, 0, 0, 2);
    ADD_FAILURE() << "no error";
  } catch (const DeviceError& e) {
    EXPECT_THAT(e.what(), AllOf(HasSubstr("ridge_volume"), HasSubstr("stopped answering after 2 frames")));
  }
  SimRidgeSource dropping("ridge_volume", twin, {.dropout = 0.3, .seed = 4});
  dropping.configure();
  dropping.activate();
  int missing = 0;
  for (int k = 0; k < 1000; ++k) missing += static_cast<int>((!dropping.Observe({}, 0, 0, k).l.array().isFinite()).count());
  EXPECT_NEAR(missing / 3000.0, 0.3, 0.03);  // binomial sd 0.008
}

TEST(ShaftPlacement, TheRobotsTargetPutsTheShaftAtTheLocation) {
  ShaftPlacement p{RigidTransform::FromRotationVector({kPi, 0, 0}, {-450, -150, 250}),
                   RigidTransform::FromRotationVector({0.1, -0.2, 0}, {0, 0, 150})};
  for (const MarkerLocation& w : PaperMarkerLocations()) {
    double t = 1;
    const MarkerLocation back = p.LocationOf(p.WristTarget(w), &t);
    EXPECT_NEAR(back.x, w.x, 1e-9);
    EXPECT_NEAR(back.z, w.z, 1e-9);
    EXPECT_NEAR(back.phi, w.phi, 1e-12);
    EXPECT_NEAR(t, 0, 1e-9);
  }
  // Moving the wrist 2 mm back along the shaft moves the marker centre by -2.
  const MarkerLocation w{5, 40, 50 * kDeg};
  const RigidTransform shaft = p.ImageShaft(w);
  const RigidTransform back_2mm = RigidTransform(Eigen::Matrix3d::Identity(), -2 * shaft.rotation().col(2));
  double t = 0;
  const MarkerLocation moved = p.LocationOf(p.T_base_image * back_2mm * shaft * p.T_wrist_shaft.inverse(), &t);
  EXPECT_NEAR(t, -2, 1e-9);
  EXPECT_NEAR(moved.x, w.x, 1e-9);
  EXPECT_NEAR(moved.z, w.z, 1e-9);
  EXPECT_EQ(PaperMarkerLocations().size(), 15u);
}

}  // namespace
}  // namespace calbench::rigs
