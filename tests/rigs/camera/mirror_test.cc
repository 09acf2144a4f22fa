// Mirrors in the twin: a board seen only through a back-silvered mirror.
// The rendered image, OpenCV's detector and the analytic via-mirror truth
// must agree, and the glass thickness must visibly matter.
#include <gtest/gtest.h>

#include <cmath>

#include "libcal/camera/detection.h"
#include "libcal/geometry/plane.h"
#include "rigs/camera/simulated_camera.h"
#include "tests/rigs/camera/test_util.h"

namespace calbench {
namespace {

using test::Deg;

const ChessboardPattern kSmallBoard{4, 4, 10.0, 10.0};

Mirror BackSilveredMirror() {
  Mirror m;
  // Facing the camera (mirror z towards -z_camera), turned 25 deg about y.
  const Eigen::Matrix3d R =
      ExpSO3({0, Deg(-25), 0}) * Eigen::Matrix3d(Eigen::Vector3d(1, -1, -1).asDiagonal());
  m.T_camera_mirror = RigidTransform(R, {0, 0, 300});
  m.width_mm = m.height_mm = 120;
  m.kind = Mirror::BackSilvered;
  m.glass_thickness_mm = 2;
  m.refractive_index = 1.52;
  return m;
}

// The board placed where its (first-surface) mirror image sits frontal at
// `virtual_centre`: the real board is that pose reflected across the mirror.
RigidTransform BoardSeenInMirror(const Mirror& m, const Eigen::Vector3d& virtual_centre) {
  const RigidTransform T_virtual = test::BoardPose(kSmallBoard, virtual_centre, Deg(10), Deg(-8));
  const Plane plane = Plane::FromFrameXY(m.T_camera_mirror);
  const Eigen::Matrix3d S = ReflectionMatrix(plane.normal);
  // S R has det -1; flipping the board z (the print is two-sided) makes it
  // a proper rotation with the same in-plane axes.
  const Eigen::Matrix3d R = S * T_virtual.rotation() * Eigen::Vector3d(1, 1, -1).asDiagonal();
  return {R, ReflectPoint(plane, T_virtual.translation())};
}

Scene MirrorScene(Mirror::Kind kind) {
  Scene scene;
  Mirror m = BackSilveredMirror();
  m.kind = kind;
  scene.AddMirror(m);
  scene.AddTarget(kSmallBoard, BoardSeenInMirror(m, {5, -5, 560}));
  return scene;
}

TEST(Mirror, BoardIsSeenOnlyThroughTheMirror) {
  SimulatedCamera cam("twin", NeedlePaperCamera());
  cam.SetScene(MirrorScene(Mirror::BackSilvered));
  const TrueCornerViews truth = cam.TrueCorners(0);
  for (const CornerView& v : truth.direct) EXPECT_FALSE(v.visible);
  for (const CornerView& v : truth.via_mirror[0]) EXPECT_TRUE(v.visible);
}

TEST(Mirror, GlassThicknessShiftsTheImageByMoreThanAPixel) {
  SimulatedCamera back("back", NeedlePaperCamera()), front("front", NeedlePaperCamera());
  back.SetScene(MirrorScene(Mirror::BackSilvered));
  front.SetScene(MirrorScene(Mirror::FirstSurface));
  const auto b = test::Pixels(back.TrueCorners(0).via_mirror[0]);
  const auto f = test::Pixels(front.TrueCorners(0).via_mirror[0]);
  const double rms = test::Rms(b, f);
  std::printf("back-silvered vs first-surface: %.3f px RMS\n", rms);
  EXPECT_GT(rms, 1.0);
}

TEST(Mirror, VirtualPointReproducesTheSlabRayPath) {
  // Trace the slab path forward from the solved virtual point: camera ->
  // front hit, refract (Snell), reflect at z = -t, refract out at the exit
  // point; the outgoing ray must pass through the real point.
  const Mirror m = BackSilveredMirror();
  const RigidTransform T_mirror_camera = m.T_camera_mirror.inverse();
  const Eigen::Vector3d p_camera = BoardSeenInMirror(m, {5, -5, 560}).translation();
  const MirrorImage img = ImageInMirror(m, p_camera);
  ASSERT_TRUE(img.valid);
  const Eigen::Vector3d c = T_mirror_camera.translation();
  const Eigen::Vector3d F = T_mirror_camera * img.front_hit;
  const Eigen::Vector3d d = (F - c).normalized();
  EXPECT_NEAR(F.z(), 0, 1e-9);
  const double sin_t = std::hypot(d.x(), d.y());
  const double sin_g = sin_t / m.refractive_index;
  const double tan_g = sin_g / std::sqrt(1 - sin_g * sin_g);
  const Eigen::Vector2d lateral = Eigen::Vector2d(d.x(), d.y()) / sin_t;
  const Eigen::Vector2d exit_xy = F.head<2>() + 2 * m.glass_thickness_mm * tan_g * lateral;
  const Eigen::Vector3d exit = T_mirror_camera * img.exit_point;
  EXPECT_NEAR((exit.head<2>() - exit_xy).norm(), 0, 1e-9);
  // Outgoing direction = plain reflection of d; it must reach the point.
  const Eigen::Vector3d out(d.x(), d.y(), -d.z());
  const Eigen::Vector3d p = T_mirror_camera * p_camera;
  const Eigen::Vector3d to_p = p - exit;
  EXPECT_NEAR(to_p.normalized().cross(out).norm(), 0, 1e-9);
  // And the camera sees the virtual point along d.
  const Eigen::Vector3d v = T_mirror_camera * img.virtual_point;
  EXPECT_NEAR((v - c).normalized().cross(d).norm(), 0, 1e-9);
}

// The renderer is checked against the project's detector (OpenCV locates,
// RefineChessboardSaddles refines), the most accurate corners there are:
// OpenCV's own sub-pixel corners are off by 0.05-0.2 px on these small
// boards, which would hide a renderer error of that size.
TEST(Mirror, DetectedCornersMatchTheBackSilveredTruth) {
  SimulatedCamera cam("twin", NeedlePaperCamera());
  cam.SetScene(MirrorScene(Mirror::BackSilvered));
  const ImageU8 image = cam.ApplySensor(cam.RenderIrradiance(), 3);
  const auto detection = DetectChessboard(image, {4, 4, 1.0});
  ASSERT_TRUE(detection);
  const auto found = &detection->pixels;
  const auto truth = test::Pixels(cam.TrueCorners(0).via_mirror[0]);
  const double rms = test::NearestRms(*found, truth);
  std::printf("mirror: detected vs back-silvered truth %.4f px RMS\n", rms);
  EXPECT_LT(rms, 0.1);
  // The first-surface model would be wrong by far more than that.
  SimulatedCamera thin("thin", NeedlePaperCamera());
  thin.SetScene(MirrorScene(Mirror::FirstSurface));
  EXPECT_GT(test::NearestRms(*found, test::Pixels(thin.TrueCorners(0).via_mirror[0])), 0.5);
}

TEST(Mirror, FaintFrontSurfaceGhostKeepsTheBoardDetectable) {
  Scene scene = MirrorScene(Mirror::BackSilvered);
  scene.mirrors[0].front_reflectance = 0.04;
  SimulatedCamera cam("twin", NeedlePaperCamera());
  cam.SetScene(scene);
  const ImageU8 image = cam.ApplySensor(cam.RenderIrradiance(), 4);
  const auto detection = DetectChessboard(image, {4, 4, 1.0});
  ASSERT_TRUE(detection);
  const auto found = &detection->pixels;
  // The ghost, ~3 px off and 4 % bright, pulls the corners by ~0.1 px: a
  // real bias of uncoated back-silvered mirrors, bounded here.
  const double rms = test::NearestRms(*found, test::Pixels(cam.TrueCorners(0).via_mirror[0]));
  std::printf("mirror with 4 %% ghost: %.4f px RMS\n", rms);
  EXPECT_LT(rms, 0.3);
}

// The needle paper's mirror: a reflective area with a 6x8-square 5 mm board
// glued beside it on the glass.
Scene NeedlePaperMirrorScene(const Eigen::Vector2d& board_origin) {
  Mirror m = BackSilveredMirror();
  m.T_camera_mirror = RigidTransform(ExpSO3({Deg(8), Deg(-12), 0}) *
                                         Eigen::Matrix3d(Eigen::Vector3d(1, -1, -1).asDiagonal()),
                                     {0, 0, 300});
  m.width_mm = 100;
  m.height_mm = 60;
  m.reflective_region = Rect2{-50, -30, 10, 30};
  const ChessboardPattern board{5, 7, 5.0, 2.0};  // 6 x 8 squares
  Scene scene;
  scene.AddMirror(m);
  scene.AddTarget(board, BoardOnMirror(m, board, board_origin, 1.0));
  return scene;
}

TEST(Mirror, BoardOnTheMirrorMustNotOverlapTheReflectiveRegion) {
  SimulatedCamera cam("twin", NeedlePaperCamera());
  EXPECT_NO_THROW(cam.SetScene(NeedlePaperMirrorScene({12, -22})));
  EXPECT_THROW(cam.SetScene(NeedlePaperMirrorScene({0, -22})), std::invalid_argument);
}

TEST(Mirror, BoardGluedOnTheMirrorIsDetectedDirectly) {
  SimulatedCamera cam("twin", NeedlePaperCamera());
  cam.SetScene(NeedlePaperMirrorScene({12, -22}));
  const TrueCornerViews truth = cam.TrueCorners(0);
  for (const CornerView& v : truth.direct) EXPECT_TRUE(v.visible);
  const ImageU8 image = cam.ApplySensor(cam.RenderIrradiance(), 5);
  const auto detection = DetectChessboard(image, {5, 7, 1.0});
  ASSERT_TRUE(detection);
  const auto found = &detection->pixels;
  const double rms = test::OrderedRms(*found, test::Pixels(truth.direct));
  std::printf("board on the mirror: %.4f px RMS\n", rms);
  EXPECT_LT(rms, 0.05);
}

}  // namespace
}  // namespace calbench
