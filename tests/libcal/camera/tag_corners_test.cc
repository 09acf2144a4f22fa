// RefineTagCorners scored against the ray-traced twin's true corners: 3 x 3
// tag36h11 AprilGrids (30 mm tags, no corner squares: L-corners) at strong
// tilt and blur, through an undistorted twin and through the needle
// paper's OPENCV5 lens (k1 = -0.23) near the image border, where edges are
// visibly curved. Edge pixels are resampled 16 x 16, so the rendered edges
// are exact to ~1/256 of a pixel and what remains is the refinement's own
// error plus noise (read noise sigma 2 grey levels).
#include "libcal/camera/tag_corners.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "libcal/camera/apriltag_api.h"
#include "libcal/camera/detection.h"
#include "rigs/camera/simulated_camera.h"

namespace calbench {
namespace {

constexpr double kPi = 3.14159265358979323846;

LensModel UndistortedTwin() {
  const LensModel n = NeedlePaperCamera();
  return LensModel("LENSMODEL_OPENCV5", {n.fx(), n.fy(), n.cx(), n.cy(), 0, 0, 0, 0, 0}, n.imager());
}

AprilGridPattern SmallGrid() {
  AprilGridPattern g;
  g.tag_cols = 3;
  g.tag_rows = 3;
  return g;
}

Eigen::Matrix3d Rx(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix(); }
Eigen::Matrix3d Ry(double a) { return Eigen::AngleAxisd(a, Eigen::Vector3d::UnitY()).toRotationMatrix(); }

// The grid's front (+z, Kalibr's printed face) towards the camera, tilted
// about its x then y axis, its centre at `centre` (camera frame, mm).
RigidTransform GridPose(const AprilGridPattern& g, double tilt_x, double tilt_y, const Eigen::Vector3d& centre) {
  const Rect2 e = Extent(g);
  const Eigen::Vector3d middle(0.5 * (e.x_min + e.x_max), 0.5 * (e.y_min + e.y_max), 0);
  const Eigen::Matrix3d R = Rx(tilt_x) * Ry(tilt_y) * Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix();
  return RigidTransform(R, centre - R * middle);
}

struct Rendered {
  ImageU8 image;
  TrueCornerViews truth;
};

Rendered Render(const LensModel& lens, const RigidTransform& T, double blur, std::uint64_t seed) {
  RenderOptions ro;
  ro.blur_sigma_px = blur;
  ro.edge_samples_per_axis = 16;
  SimulatedCamera cam("sim", lens, ro);
  Scene scene;
  scene.AddTarget(SmallGrid(), T);
  cam.SetScene(scene);
  return {cam.ApplySensor(cam.RenderIrradiance(), seed), cam.TrueCorners(0)};
}

struct Score {
  int tags = 0, refined = 0;
  double sum_sq = 0, worst_tag = 0;
  Eigen::Vector2d sum = Eigen::Vector2d::Zero();
  double Rms() const { return std::sqrt(sum_sq / (4.0 * refined)); }
  Eigen::Vector2d Mean() const { return sum / (4.0 * refined); }
};

// Refines every decoded tag of the views and scores it against the truth.
Score ScoreViews(const std::vector<Rendered>& views, const TagCornerOptions& options = {}) {
  Score s;
  for (const Rendered& v : views) {
    for (const AprilTagDetection& tag : DetectTag36h11(v.image, {1.0, 0, 1})) {
      ++s.tags;
      const std::optional<RefinedTagCorners> r = RefineTagCorners(v.image, tag.corners, options);
      if (!r) continue;
      ++s.refined;
      double tag_sq = 0;
      for (std::size_t k = 0; k < 4; ++k) {
        const Eigen::Vector2d e = r->corners[k] - v.truth.direct[std::size_t(4 * tag.id) + k].pixel;
        s.sum += e;
        tag_sq += e.squaredNorm();
      }
      s.sum_sq += tag_sq;
      s.worst_tag = std::max(s.worst_tag, std::sqrt(tag_sq / 4));
    }
  }
  return s;
}

void Print(const char* label, const Score& s) {
  std::printf("%s: %d of %d tags refined, rms %.4f px, worst tag %.4f px, mean error (%.4f, %.4f) px\n", label,
              s.refined, s.tags, s.Rms(), s.worst_tag, s.Mean().x(), s.Mean().y());
}

// Noise budget behind the tolerances below: an edge pixel's grey level has
// sigma 2 and the edge's slope there is contrast / (sqrt(2 pi) blur), with
// ~150 grey levels of contrast and blur ~1.05 px (1 px optics + pixel
// area); each of the 2-3 band pixels per pixel of edge length therefore
// places the edge to ~0.035 px, and the ~15-40 px of fitted edge to
// ~0.01 px; extrapolated to the corner and shared by two edges, ~0.01-
// 0.02 px per corner coordinate. Over ~30 tags (120 corners) the mean of
// an unbiased estimate stays within ~0.005 px; the tolerances allow 2-3x
// that for the rendering's residual edge error (1/32 px steps), while a
// bias of the kind libapriltag shows (0.1-0.3 px on the worst tags) would
// be far outside. Measured: undistorted 0.015 px RMS, worst tag 0.024 px,
// mean error < 0.001 px; distorted 0.017 px, 0.039 px, 0.003 px (straight
// fits there: 0.087 px RMS, worst tag 0.16 px).
TEST(TagCorners, UnbiasedAtStrongTiltAndBlurUndistorted) {
  std::vector<Rendered> views;
  int seed = 1;
  for (double tilt : {-1.0, 1.0}) {
    views.push_back(Render(UndistortedTwin(), GridPose(SmallGrid(), tilt * 55 * kPi / 180, 20 * kPi / 180, {-60, 30, 420}), 1.0, seed++));
    views.push_back(Render(UndistortedTwin(), GridPose(SmallGrid(), 15 * kPi / 180, tilt * 55 * kPi / 180, {70, -40, 450}), 1.0, seed++));
  }
  const Score s = ScoreViews(views);
  Print("undistorted, tilt 55 deg, blur 1 px", s);
  EXPECT_GE(s.tags, 30);
  EXPECT_EQ(s.refined, s.tags);
  EXPECT_LT(s.Rms(), 0.04);
  EXPECT_LT(s.worst_tag, 0.08);
  EXPECT_LT(s.Mean().cwiseAbs().maxCoeff(), 0.015);
}

// Tags of ~100-140 px towards the image corners, where the needle paper's
// lens visibly bends their edges: fitted straight, the corners come out
// 0.09 px RMS off (worst tag 0.16 px, measured); the curved fit must stay
// at the noise level of the undistorted case.
TEST(TagCorners, FollowsEdgesCurvedByDistortion) {
  std::vector<Rendered> views;
  int seed = 11;
  for (double tilt : {-1.0, 1.0}) {
    views.push_back(Render(NeedlePaperCamera(), GridPose(SmallGrid(), tilt * 40 * kPi / 180, 10 * kPi / 180, {-75, -35, 350}), 0.8, seed++));
    views.push_back(Render(NeedlePaperCamera(), GridPose(SmallGrid(), 10 * kPi / 180, tilt * 40 * kPi / 180, {60, 40, 350}), 0.8, seed++));
  }
  const Score curved = ScoreViews(views);
  TagCornerOptions straight_options;
  straight_options.fit_curvature = false;
  const Score straight = ScoreViews(views, straight_options);
  Print("distorted, curved fit", curved);
  Print("distorted, straight fit", straight);
  EXPECT_GE(curved.tags, 30);
  EXPECT_EQ(curved.refined, curved.tags);
  EXPECT_LT(curved.Rms(), 0.04);
  EXPECT_LT(curved.worst_tag, 0.08);
  EXPECT_LT(curved.Mean().cwiseAbs().maxCoeff(), 0.015);
  EXPECT_LT(curved.Rms(), straight.Rms());
}

// A refinement that cannot be trusted returns nullopt rather than corners.
TEST(TagCorners, BlankImageIsRejected) {
  const ImageU8 blank(200, 200, 128);
  const std::array<Eigen::Vector2d, 4> square = {Eigen::Vector2d(50, 150), Eigen::Vector2d(150, 150),
                                                 Eigen::Vector2d(150, 50), Eigen::Vector2d(50, 50)};
  EXPECT_FALSE(RefineTagCorners(blank, square));
}

// A tag cut by the image border: its edge bands leave the image.
TEST(TagCorners, TagCutByImageBorderIsRejected) {
  const LensModel lens = UndistortedTwin();
  // Tag 0 (the grid's bottom-left tag, 39 mm left of the grid's centre)
  // straddles the left image border.
  const Rendered v = Render(lens, GridPose(SmallGrid(), 0, 0, {-(lens.cx() / lens.fx()) * 400 + 39, 0, 400}), 0.8, 21);
  std::array<Eigen::Vector2d, 4> cut;
  int outside = 0;
  for (std::size_t k = 0; k < 4; ++k) {
    cut[k] = v.truth.direct[k].pixel;
    outside += cut[k].x() < 0;
  }
  ASSERT_EQ(outside, 2);  // two corners off the image, two on it
  EXPECT_FALSE(RefineTagCorners(v.image, cut));
}

// Starting corners far off (a misdecoded quad): dropped, or found
// correctly anyway - never a wrong corner.
TEST(TagCorners, FarOffStartIsDroppedNotWrong) {
  const Rendered v = Render(UndistortedTwin(), GridPose(SmallGrid(), 0.5, 0.3, {0, 0, 420}), 0.8, 31);
  int dropped = 0;
  for (double offset : {3.0, 5.0, 8.0}) {
    for (int tag = 0; tag < 9; ++tag) {
      std::array<Eigen::Vector2d, 4> start;
      for (std::size_t k = 0; k < 4; ++k) {
        start[k] = v.truth.direct[std::size_t(4 * tag) + k].pixel + Eigen::Vector2d(offset, -offset);
      }
      const std::optional<RefinedTagCorners> r = RefineTagCorners(v.image, start);
      if (!r) {
        ++dropped;
        continue;
      }
      for (std::size_t k = 0; k < 4; ++k) {
        EXPECT_LT((r->corners[k] - v.truth.direct[std::size_t(4 * tag) + k].pixel).norm(), 0.1)
            << "offset " << offset << " tag " << tag << " corner " << k;
      }
    }
  }
  EXPECT_GT(dropped, 0);
}

// Through DetectAprilGrid, on a grid partly outside the image: every tag
// it keeps is accurate, the cut ones are dropped.
TEST(TagCorners, DetectAprilGridKeepsOnlyAccurateTags) {
  const LensModel lens = NeedlePaperCamera();
  const Rendered v = Render(lens, GridPose(SmallGrid(), 0.6, -0.4, {-(lens.cx() / lens.fx()) * 300 + 30, 20, 300}), 0.8, 41);
  const AprilGridPattern g = SmallGrid();
  const auto d = DetectAprilGrid(v.image, {g.tag_cols, g.tag_rows, g.tag_size_mm, g.tag_spacing_ratio, g.first_id});
  ASSERT_TRUE(d);
  int kept = 0, cut = 0;
  for (std::size_t t = 0; t < 9; ++t) {
    bool visible = true;
    for (std::size_t k = 0; k < 4; ++k) visible = visible && v.truth.direct[4 * t + k].visible;
    cut += !visible;
    if (!d->IsValid(4 * t)) continue;
    ++kept;
    EXPECT_TRUE(visible) << "tag " << t;
    double sum = 0;
    for (std::size_t k = 0; k < 4; ++k) sum += (d->pixels[4 * t + k] - v.truth.direct[4 * t + k].pixel).squaredNorm();
    EXPECT_LT(std::sqrt(sum / 4), 0.1) << "tag " << t;
  }
  std::printf("partial grid: %d tags kept, %d cut by the border\n", kept, cut);
  EXPECT_GE(cut, 2);
  EXPECT_GE(kept, 4);
}

}  // namespace
}  // namespace calbench
