// The needle point segmentation on the B-mode twin's needle echo, against
// the twin's truth (where the needle's axis crosses the image plane).
#include "libcal/ultrasound/point_segmentation.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <stdexcept>

#include "rigs/ultrasound/bmode_twin.h"

namespace calbench {
namespace {

using ::testing::HasSubstr;
using rigs::BModeFrame;
using rigs::BModeTwin;
using rigs::NeedleTarget;

constexpr double kPi = std::numbers::pi;

BModeTwin Twin(double scatterers = 2, int width = 320, int height = 240) {
  rigs::ScannerSettings scanner;
  scanner.width = width;
  scanner.height = height;
  rigs::Medium medium;
  medium.scatterer_density_per_mm3 = scatterers;
  medium.seed = 3;
  return BModeTwin(rigs::LinearProbe{}, scanner, medium);
}

Phantom Bath() {
  Phantom p;
  p.id = "water-bath";
  return p;
}

// The needle crossing the image plane at (x, depth) mm of the array frame,
// tilted by tilt_deg to the plane, rising out of it towards -y (the water
// surface) and +z.
NeedleTarget NeedleAt(double x, double depth, double tilt_deg = 42, std::uint64_t seed = 1) {
  const double t = tilt_deg * kPi / 180;
  NeedleTarget n;
  n.point = {x, depth, 0};
  n.direction = {0.1, -std::cos(t), std::sin(t)};
  n.seed = seed;
  return n;
}

// The bench's images: 640 x 480 over 40 mm, speckle of 10 scatterers per
// mm^3 (the twin's default), the needle tilted 42 deg.
TEST(PointSegmentation, FindsTheNeedleCrossingWithinTheSpeckleLimit) {
  const BModeTwin twin = Twin(10, 640, 480);
  Eigen::Vector2d sum = Eigen::Vector2d::Zero(), sum_sq = Eigen::Vector2d::Zero();
  const int n = 26;
  for (int i = 0; i < n; ++i) {
    const BModeFrame f = twin.Render(Bath(), RigidTransform(), i, {NeedleAt(-12 + 2 * (i % 13), i < 13 ? 10 : 20, 42, 100 + i)});
    ASSERT_EQ(f.needles.size(), 1u);
    ASSERT_TRUE(f.needles[0].in_image);
    const PointSegmentation s = SegmentNeedlePoint(f.image, twin.truth().pixel_spacing_mm);
    ASSERT_TRUE(s.found) << "frame " << i << ": " << s.reason;
    const Eigen::Vector2d e = s.image_mm - f.needles[0].image_mm;
    EXPECT_NEAR(s.image_mm.x(), s.pixel.x() * twin.truth().pixel_spacing_mm.x(), 1e-12);
    sum += e;
    sum_sq += e.cwiseAbs2();
    // A 1.3 mm needle at 42 deg through a ~1 mm elevation beam.
    EXPECT_GT(s.blob_area_mm2, 0.5);
    EXPECT_LT(s.blob_area_mm2, 8);
  }
  const Eigen::Vector2d mean = sum / n, rms = (sum_sq / n).cwiseSqrt();
  std::printf("segmentation error vs truth over %d frames: mean (%.3f, %.3f) mm, RMS (%.3f, %.3f) mm\n", n, mean.x(),
              mean.y(), rms.x(), rms.y());
  // The centroid of a speckled blob moves by about its extent (0.3 mm
  // lateral, 0.6 mm axial) over the square root of the speckle cells in it
  // (~50: 3 mm^2 over ~0.4 x 0.16 mm cells): ~0.05 and ~0.09 mm. Twice
  // that bounds the RMS of 26 frames; the echo of the needle's near wall
  // instead of its centre would be 0.65 mm / sin(42 deg) ~ 1 mm shallower,
  // a pixel-to-mm slip (e.g. the nominal 1540 m/s axial scale in a 1480 m/s
  // bath) 4 % of the depth, 0.4-0.8 mm.
  EXPECT_LT(rms.x(), 0.10);
  EXPECT_LT(rms.y(), 0.20);
  // No bias beyond 3 standard errors of the mean (0.03 mm) plus the
  // elevation beam's asymmetry about the plane over depth (~0.03 mm).
  EXPECT_LT(std::abs(mean.x()), 0.06);
  EXPECT_LT(std::abs(mean.y()), 0.08);
}

// The blob is the point-spread function across the needle: wider where the
// transmit beam has spread beyond its focus (20 mm). A thin wire (0.1 mm),
// so that the beam, not the needle, sets the width.
TEST(PointSegmentation, EchoWidensWithTheBeam) {
  const BModeTwin twin = Twin(0, 640, 480);
  const auto lateral = [&](double depth) {
    double sum = 0;
    for (int i = 0; i < 4; ++i) {
      NeedleTarget wire = NeedleAt(-3 + 2 * i, depth, 42, 7 + i);
      wire.radius_mm = 0.1;
      const BModeFrame f = twin.Render(Bath(), RigidTransform(), i, {wire});
      const PointSegmentation s = SegmentNeedlePoint(f.image, twin.truth().pixel_spacing_mm);
      EXPECT_TRUE(s.found) << s.reason;
      sum += std::sqrt(s.spread_mm2(0, 0));
    }
    return sum / 4;
  };
  const double at_focus = lateral(20), deep = lateral(36);
  const double beam_ratio = twin.BeamAt(36).lateral_mm / twin.BeamAt(20).lateral_mm;
  std::printf("lateral spread at 20 mm %.3f mm, at 36 mm %.3f mm (beam sigma %.3f, %.3f mm)\n", at_focus, deep,
              twin.BeamAt(20).lateral_mm, twin.BeamAt(36).lateral_mm);
  EXPECT_GT(deep / at_focus, 1 + 0.5 * (beam_ratio - 1));
}

TEST(PointSegmentation, CrossingTruthIsTheAxisInThePlane) {
  const BModeTwin twin = Twin(0);
  NeedleTarget n = NeedleAt(3, 15, 42);
  n.point += 5 * n.direction;  // any point of the axis
  const rigs::NeedleCrossingTruth t = twin.NeedleCrossing(n, RigidTransform());
  ASSERT_TRUE(t.crosses);
  EXPECT_TRUE(t.in_image);
  // Array frame = transducer frame here; the image frame starts at the
  // first scan line's lateral position.
  const Eigen::Vector3d expected = twin.truth().T_transducer_image.inverse() * Eigen::Vector3d(3, 15, 0);
  EXPECT_NEAR((t.image_mm - expected.head<2>()).norm(), 0, 1e-9);
  EXPECT_NEAR(t.tilt_rad, std::asin(std::sin(42 * kPi / 180) / n.direction.norm()), 1e-9);
  n.direction = {1, 0.2, 0};  // in the plane: no crossing
  EXPECT_FALSE(twin.NeedleCrossing(n, RigidTransform()).crosses);
}

TEST(PointSegmentation, FrameWithoutNeedleIsNoEcho) {
  const BModeTwin twin = Twin(10);
  const BModeFrame f = twin.Render(Bath(), RigidTransform(), 0);
  const PointSegmentation s = SegmentNeedlePoint(f.image, twin.truth().pixel_spacing_mm);
  EXPECT_FALSE(s.found);
  EXPECT_THAT(s.reason, HasSubstr("no needle echo found"));
}

TEST(PointSegmentation, NeedleAtTheImageEdgeIsRefused) {
  const BModeTwin twin = Twin(2);
  const BModeFrame f = twin.Render(Bath(), RigidTransform(), 0, {NeedleAt(-18.9, 15)});
  const PointSegmentation s = SegmentNeedlePoint(f.image, twin.truth().pixel_spacing_mm);
  EXPECT_FALSE(s.found);
  EXPECT_THAT(s.reason, HasSubstr("edge"));
}

TEST(PointSegmentation, TwoNeedlesAreAmbiguous) {
  const BModeTwin twin = Twin(2);
  const BModeFrame f = twin.Render(Bath(), RigidTransform(), 0, {NeedleAt(-6, 15, 42, 1), NeedleAt(6, 15, 42, 2)});
  const PointSegmentation s = SegmentNeedlePoint(f.image, twin.truth().pixel_spacing_mm);
  EXPECT_FALSE(s.found);
  EXPECT_THAT(s.reason, HasSubstr("two needle-like echoes"));
  // A window around one of them finds it.
  PointSegmentationOptions left;
  left.u_max = 150;
  const PointSegmentation one = SegmentNeedlePoint(f.image, twin.truth().pixel_spacing_mm, left);
  ASSERT_TRUE(one.found) << one.reason;
  EXPECT_NEAR((one.image_mm - f.needles[0].image_mm).norm(), 0, 0.3);
}

TEST(PointSegmentation, LargeEchoIsNotANeedle) {
  ImageU8 image(200, 200, 10);
  for (int v = 80; v < 120; ++v)
    for (int u = 20; u < 180; ++u) image.at(u, v) = 200;  // a wall 16 x 4 mm
  const PointSegmentation s = SegmentNeedlePoint(image, {0.1, 0.1});
  EXPECT_FALSE(s.found);
  EXPECT_THAT(s.reason, HasSubstr("more than a needle's cross-section"));
}

TEST(PointSegmentation, SyntheticBlobCentreIsSubPixel) {
  // A Gaussian blob at a non-integer centre: the weighted centroid is
  // unbiased for a symmetric blob, to the 8-bit rounding and the blob's
  // boundary on the pixel grid (~0.01 px).
  ImageU8 image(100, 80, 5);
  const Eigen::Vector2d c(41.37, 33.81);
  for (int v = 0; v < 80; ++v)
    for (int u = 0; u < 100; ++u)
      image.at(u, v) = std::uint8_t(std::lround(5 + 200 * std::exp(-((u - c.x()) * (u - c.x()) / 18 + (v - c.y()) * (v - c.y()) / 32))));
  const PointSegmentation s = SegmentNeedlePoint(image, {0.1, 0.2});
  ASSERT_TRUE(s.found) << s.reason;
  EXPECT_NEAR(s.pixel.x(), c.x(), 0.03);
  EXPECT_NEAR(s.pixel.y(), c.y(), 0.03);
  EXPECT_NEAR(s.image_mm.y(), s.pixel.y() * 0.2, 1e-12);
}

TEST(PointSegmentation, BadInputIsRefusedByName) {
  const ImageU8 image(50, 50, 0);
  EXPECT_THROW(SegmentNeedlePoint(ImageU8(), {0.1, 0.1}), std::invalid_argument);
  EXPECT_THAT([&] { SegmentNeedlePoint(image, {0, 0.1}); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("pixel spacing")));
  PointSegmentationOptions o;
  o.u_min = 60;
  EXPECT_THAT([&] { SegmentNeedlePoint(image, {0.1, 0.1}, o); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("search window")));
}

}  // namespace
}  // namespace calbench
