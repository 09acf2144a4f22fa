#include "libcal/marker/shaft_segmentation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "tests/libcal/marker/synthetic_shaft_volume.h"
#include "tests/libcal/marker/twin_volumes.h"

namespace calbench {
namespace {

using testing::MakeShaftVolume;
using testing::AngleDeg;
using testing::SyntheticShaft;

// Synthetic volumes (exact truth, cheap): the behaviour of each rule.

TEST(ShaftSegmentation, FindsTheSyntheticAxisAndFrameA) {
  const SyntheticShaft shaft;
  const Volume volume = MakeShaftVolume(shaft);
  ShaftSegmentationOptions options;
  options.tip_direction = shaft.direction;
  const ShaftSegmentation seg = SegmentShaft(volume, options);
  ASSERT_TRUE(seg.ok()) << seg.reason;
  EXPECT_EQ(seg.oriented_by, AxisOrientation::kTipDirection);
  // PCA fits the echoing half of the shaft, whose visible arc narrows as
  // the beam meets the surface more obliquely away from the foot of the
  // apex: its centroid (0.64 r .. r off the axis, r = 1.5 mm) drifts by up
  // to ~0.5 mm over the ~25 mm seen, a tilt of ~1.2 deg, on top of the
  // direction's noise (rms / (L sqrt(N / 12)) ~ 0.4 deg for ~450 points).
  // Detection's refinement removes the tilt (ridge_detection_test).
  EXPECT_LT(AngleDeg(seg.frame.z_axis(), shaft.direction), 2.0);
  EXPECT_GT(seg.frame.z_axis().dot(shaft.direction), 0);
  // PCA runs through the echoing top half: it is off the axis toward the
  // apex, by less than the radius.
  EXPECT_LT(seg.axis.Distance(shaft.point), shaft.radius + 0.3);
  // Frame A: y toward the apex, orthonormal, the origin on the boundary.
  const Eigen::Vector3d to_apex = shaft.apex - seg.frame.origin();
  EXPECT_GT(seg.frame.y_axis().dot(to_apex), 0);
  EXPECT_NEAR(seg.frame.y_axis().dot(seg.frame.z_axis()), 0, 1e-12);
  EXPECT_NEAR(seg.frame.x_axis().dot(to_apex), 0, 1e-9);
  const Eigen::Vector3d g = volume.VoxelCoordinates(seg.frame.origin());
  const bool on_boundary = (g.array().abs() < 1e-6).any() ||
                           std::abs(g.x() - (volume.size[0] - 1)) < 1e-6 ||
                           std::abs(g.y() - (volume.size[1] - 1)) < 1e-6 ||
                           std::abs(g.z() - (volume.size[2] - 1)) < 1e-6;
  EXPECT_TRUE(on_boundary) << g.transpose();
  EXPECT_GT(seg.frame.length_in_volume, 20);
  EXPECT_LE(seg.support_end, seg.frame.length_in_volume + 1);
}

TEST(ShaftSegmentation, DeterministicForASeed) {
  const Volume volume = MakeShaftVolume(SyntheticShaft{});
  ShaftSegmentationOptions options;
  options.max_points = 200;  // forces the random subsample
  const ShaftSegmentation a = SegmentShaft(volume, options), b = SegmentShaft(volume, options);
  ASSERT_TRUE(a.ok()) << a.reason;
  EXPECT_EQ(a.sampled_points, 200);
  EXPECT_EQ(a.axis.direction, b.axis.direction);
  EXPECT_EQ(a.frame.origin(), b.frame.origin());
  options.seed = 7;
  const ShaftSegmentation c = SegmentShaft(volume, options);
  ASSERT_TRUE(c.ok()) << c.reason;
  // Another subsample for the cells and RANSAC; the final PCA on the
  // band's voxels gives the same axis.
  EXPECT_LT(AngleDeg(a.axis.direction, c.axis.direction), 0.1);
}

TEST(ShaftSegmentation, EmptyVolumeIsTooFewBrightVoxels) {
  SyntheticShaft shaft;
  shaft.point = {0, 0, 500};  // far outside
  const ShaftSegmentation seg = SegmentShaft(MakeShaftVolume(shaft, {40, 30, 40}), {});
  EXPECT_EQ(seg.status, ShaftStatus::kTooFewBrightVoxels);
  EXPECT_NE(seg.reason.find("fewer than"), std::string::npos) << seg.reason;
}

TEST(ShaftSegmentation, BlobAndScatteredSpeckleAreNoShaft) {
  Volume volume = Volume::Zeros({60, 50, 60}, {0.301, 0.386, 0.314}, {0, 0, 0});
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> x(0, 59), y(0, 49), z(0, 59);
  for (int k = 0; k < 3000; ++k) volume.at(x(rng), y(rng), z(rng)) = 250;  // bright speckle everywhere
  const Eigen::Vector3d centre = volume.Position(30, 25, 30);
  for (int k = 0; k < 60; ++k)
    for (int j = 0; j < 50; ++j)
      for (int i = 0; i < 60; ++i)
        if ((volume.Position(i, j, k) - centre).norm() < 3.5) volume.at(i, j, k) = 240;  // a round blob
  const ShaftSegmentation seg = SegmentShaft(volume, {});
  EXPECT_EQ(seg.status, ShaftStatus::kNoShaft) << seg.reason;
  EXPECT_FALSE(seg.reason.empty());
  // Everything bright (a threshold far too low): every cell is isotropic,
  // and the subsample bounds the work.
  std::fill(volume.data.begin(), volume.data.end(), 200.f);
  const ShaftSegmentation all = SegmentShaft(volume, {});
  EXPECT_EQ(all.status, ShaftStatus::kNoShaft) << all.reason;
  EXPECT_EQ(all.sampled_points, ShaftSegmentationOptions{}.max_points);
}

TEST(ShaftSegmentation, InvalidVolumeIsNamed) {
  Volume volume = Volume::Zeros({20, 20, 20}, {0.3, 0.3, 0.3}, {0, 0, 0});
  volume.data.resize(10);
  const ShaftSegmentation seg = SegmentShaft(volume, {});
  EXPECT_EQ(seg.status, ShaftStatus::kInvalidVolume);
  EXPECT_FALSE(seg.reason.empty());
}

TEST(ShaftSegmentation, PredictionSelectsItsShaftAndOrientsIt) {
  // Two shafts: the long one is the default choice; a prediction near the
  // short one restricts the search to it.
  SyntheticShaft long_shaft;
  long_shaft.tip_s = 30;
  SyntheticShaft short_shaft;
  short_shaft.point = {0, 0, 40};
  short_shaft.direction = {-1, 0, -0.1};
  short_shaft.tip_s = 0;
  Volume volume = MakeShaftVolume(long_shaft);
  const Volume second = MakeShaftVolume(short_shaft);
  for (std::size_t i = 0; i < volume.data.size(); ++i) volume.data[i] = std::max(volume.data[i], second.data[i]);

  const ShaftSegmentation free = SegmentShaft(volume, {});
  ASSERT_TRUE(free.ok()) << free.reason;
  EXPECT_LT(AngleDeg(free.axis.direction, long_shaft.direction), 1.5);

  ShaftSearchRegion region;
  region.axis.point = short_shaft.point + Eigen::Vector3d(0, 0, 0.5);
  region.axis.direction = Eigen::Vector3d(-1, 0, -0.12).normalized();  // a slightly wrong prediction
  region.radius_mm = 5;
  const ShaftSegmentation tracked = SegmentShaft(volume, {}, &region);
  ASSERT_TRUE(tracked.ok()) << tracked.reason;
  EXPECT_EQ(tracked.oriented_by, AxisOrientation::kPrediction);
  EXPECT_LT(AngleDeg(tracked.axis.direction, short_shaft.direction), 1.5);
  EXPECT_GT(tracked.frame.z_axis().dot(short_shaft.direction), 0);
  EXPECT_LT(tracked.bright_points, free.bright_points);

  // A prediction where nothing is bright: too few voxels in the region.
  region.axis.point = {0, 0, 12};
  region.axis.direction = Eigen::Vector3d::UnitY();
  region.radius_mm = 2;
  EXPECT_EQ(SegmentShaft(volume, {}, &region).status, ShaftStatus::kTooFewBrightVoxels);
}


// The volume twin (speckle, depth-dependent PSF, shadowed lower half,
// specular steel): the axis against the truth.

TEST(ShaftSegmentationTwin, AxisWithinTheSpeckleNoise) {
  const rigs::VolumeTwin twin(testing::SmallTwinProbe(), testing::PaperInstrument());
  ShaftSegmentationOptions options;
  options.apex = twin.probe().apex_im;
  options.tip_direction = Eigen::Vector3d::UnitX();  // the instrument comes in from -x
  const struct {
    Eigen::Vector3d point, direction;
  } poses[] = {{{-4, 0.4, 15}, {1, 0, 0.15}}, {{0, -1, 18}, {1, 0.15, -0.2}}, {{-3, 0.5, 21}, {1, 0.05, -0.25}}};
  for (const auto& pose : poses) {
    const rigs::SimulatedVolume shot = twin.Render(testing::TwinMarkerPose(pose.point, pose.direction, 2.0), 1);
    ASSERT_TRUE(shot.truth.shaft_in_view);
    const ShaftSegmentation seg = SegmentShaft(shot.volume, options);
    ASSERT_TRUE(seg.ok()) << seg.reason;
    // The bright strip is the steel's top, ~3 mm wide over a ~19 mm chord;
    // speckle (cells of about the PSF, 0.5 mm) moves its thresholded centre
    // by ~0.1 mm per cell, ~40 cells along it: the direction's noise is
    // 0.1 sqrt(12) / (19 sqrt(40)) = 0.003 rad = 0.17 deg; the echoing arc's
    // drift with the beam's incidence adds a tilt of the same order. 1 deg.
    EXPECT_LT(AngleDeg(seg.frame.z_axis(), shot.truth.axis_direction_im), 1.0) << pose.point.transpose();
    EXPECT_GT(seg.frame.z_axis().dot(shot.truth.axis_direction_im), 0);
    // PCA runs through the echoing top, between the axis and the surface
    // (r = 1.5 mm): frame A's origin is that far off the truth, no farther.
    EXPECT_LT((seg.frame.origin() - shot.truth.T_im_A.translation()).norm(), 1.5 + 0.5);
    // The frame's y axis points toward the apex, as the truth's.
    EXPECT_GT(seg.frame.y_axis().dot(shot.truth.T_im_A.rotation().col(1)), 0.99);
  }
}

// The robot-chain bench's box (80 x 48 x 96 voxels about (3.5, 3.5, 31)
// mm, the x4 probe's 60 x 30 deg field of view) with the shaft diagonal in
// it: the box and the field of view cut the ~5 mm wide bright strip (the
// sleeve's speckle arc and its PSF tails) obliquely at its ends or along a
// side. Poses of the bench's seed-1 run (marker position, axis, roll).
TEST(ShaftSegmentationTwin, AxisAcrossTheShaftWhereTheBoxCutsTheStrip) {
  rigs::VolumeProbe probe = rigs::ReadVolumeProbeFile(std::string(CALBENCH_FIXTURES_DIR) + "/transducers/x4-volume.json");
  probe.size = {80, 48, 96};
  const Eigen::Vector3d centre(3.5, 3.5, 31);
  for (int a = 0; a < 3; ++a) probe.origin_im[a] = centre[a] - 0.5 * (probe.size[std::size_t(a)] - 1) * probe.spacing[a];
  const rigs::VolumeTwin twin(probe, testing::PaperInstrument());
  const struct {
    Eigen::Vector3d point, direction;
    double theta;
  } poses[] = {{{6.15, -1.10, 30.42}, {0.636, 0.685, 0.354}, 0.95}, {{4.24, -0.39, 30.03}, {0.705, 0.710, 0.008}, 0.57},
               {{-3.16, 0.09, 34.88}, {0.781, 0.576, 0.240}, 0.86}, {{-3.44, -1.63, 24.99}, {0.626, 0.760, 0.175}, 1.26},
               {{1.19, 0.19, 30.12}, {0.694, 0.688, 0.212}, 1.03}};
  double sum_across = 0, sum_turn = 0, worst_pca_turn = 0;
  int n = 0;
  for (const auto& pose : poses) {
    const rigs::SimulatedVolume shot = twin.Render(testing::TwinMarkerPose(pose.point, pose.direction, pose.theta), 1);
    ASSERT_TRUE(shot.truth.shaft_in_view);
    const Eigen::Matrix3d R_A = shot.truth.T_im_A.rotation();
    // Across the shaft (x_A) at the marker, and the axis' turn about y_A.
    const auto across_and_turn = [&](const Line3& axis) {
      const Eigen::Vector3d d = axis.direction.normalized();
      const Eigen::Vector3d m = shot.truth.T_im_M.translation();
      const Eigen::Vector3d nearest = axis.point + d * d.dot(m - axis.point);
      return Eigen::Vector2d((nearest - m).dot(R_A.col(0)), std::abs(d.dot(R_A.col(0))));
    };
    ShaftSegmentationOptions options;
    options.apex = twin.probe().apex_im;
    options.tip_direction = pose.direction;
    const ShaftSegmentation seg = SegmentShaft(shot.volume, options);
    ASSERT_TRUE(seg.ok()) << seg.reason;
    const Eigen::Vector2d e = across_and_turn(seg.axis);
    // On the bench's volumes (244 frames of 12 speckle seeds) the mirrored
    // support leaves 0.06 mm std across and 15 mrad of turn (the speckle of
    // a strip of ~40 PSF cells): 0.2 mm and 50 mrad are > 3 sigma.
    EXPECT_LT(std::abs(e[0]), 0.2) << pose.point.transpose();
    EXPECT_LT(e[1], 0.05) << pose.point.transpose();
    sum_across += e[0] * e[0];
    sum_turn += e[1] * e[1];
    ++n;
    // The cause: PCA of the whole band turns toward the sheared ends.
    options.mirror_passes = 0;
    const ShaftSegmentation pca = SegmentShaft(shot.volume, options);
    ASSERT_TRUE(pca.ok()) << pca.reason;
    worst_pca_turn = std::max(worst_pca_turn, across_and_turn(pca.axis)[1]);
  }
  // RMS over the poses: the noise alone (0.06 mm, 15 mrad) with margin.
  EXPECT_LT(std::sqrt(sum_across / n), 0.1);
  EXPECT_LT(std::sqrt(sum_turn / n), 0.025);
  EXPECT_GT(worst_pca_turn, 0.08);  // 0.12 rad at the last pose
}

TEST(ShaftSegmentationTwin, NoShaftInViewIsNamed) {
  // The instrument far outside the field of view: clear water is dark.
  const rigs::VolumeTwin clear(testing::SmallTwinProbe(), testing::PaperInstrument());
  const rigs::SimulatedVolume away = clear.Render(testing::TwinMarkerPose({0, 0, 200}, {1, 0, 0}, 0), 0);
  ASSERT_FALSE(away.truth.shaft_in_view);
  ShaftSegmentationOptions options;
  const ShaftSegmentation none = SegmentShaft(away.volume, options);
  EXPECT_EQ(none.status, ShaftStatus::kTooFewBrightVoxels) << none.reason;
  // A tank full of scatterers (-20 dB, above the threshold in most voxels)
  // and no instrument: bright everywhere, elongated nowhere.
  rigs::MarkedInstrument murky = testing::PaperInstrument();
  murky.echo.water = 0.1;
  const rigs::VolumeTwin tank(testing::SmallTwinProbe(), murky);
  const ShaftSegmentation speckle = SegmentShaft(tank.Render(testing::TwinMarkerPose({0, 0, 200}, {1, 0, 0}, 0), 0).volume, options);
  EXPECT_EQ(speckle.status, ShaftStatus::kNoShaft) << speckle.reason;
  EXPECT_GT(speckle.bright_points, 1000);
}

}  // namespace
}  // namespace calbench
