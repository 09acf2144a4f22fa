#include "libcal/mirror/mirror_optics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "libcal/camera/opencv_api.h"
#include "libcal/mirror/board_labelling.h"
#include "tests/libcal/mirror/test_rig.h"

namespace calbench {
namespace {

using test::BackSilvered2mm;
using test::Deg;

TEST(ReflectingDepth, MatchesTheSlabFormula) {
  const MirrorSpec spec = BackSilvered2mm();
  EXPECT_NEAR(ReflectingDepth(spec, SlabModel::kRefraction, 1.0), 2.0 / 1.52, 1e-12);
  const double c = std::cos(Deg(60));
  EXPECT_NEAR(ReflectingDepth(spec, SlabModel::kRefraction, c),
              2.0 * c / std::sqrt(1.52 * 1.52 - 0.75), 1e-12);
  EXPECT_EQ(ReflectingDepth(spec, SlabModel::kGlassThickness, c), 2.0);
  EXPECT_EQ(ReflectingDepth(spec, SlabModel::kIgnored, c), 0.0);
  MirrorSpec first = spec;
  first.surface = MirrorSurface::kFirstSurface;
  EXPECT_EQ(ReflectingDepth(first, SlabModel::kRefraction, 1.0), 0.0);
}

// Brute-force Snell trace: the ray from the camera towards the virtual
// point, refracted into the slab, reflected at the silver and refracted out,
// must pass through the real point.
Eigen::Vector3d Refract(const Eigen::Vector3d& d, const Eigen::Vector3d& n, double eta) {
  // n opposes d; eta = n1 / n2.
  const double cos_i = -n.dot(d);
  const double k = 1 - eta * eta * (1 - cos_i * cos_i);
  return eta * d + (eta * cos_i - std::sqrt(k)) * n;
}

double DistanceToTracedRay(const Plane& front, const MirrorSpec& spec, const Eigen::Vector3d& X,
                           const Eigen::Vector3d& Xv) {
  const Eigen::Vector3d n = front.normal;  // away from the camera
  double s = 0;
  const Eigen::Vector3d d0 = Xv.normalized();
  EXPECT_TRUE(IntersectRay(front, Eigen::Vector3d::Zero(), d0, &s));
  const Eigen::Vector3d p1 = s * d0;
  const Eigen::Vector3d d1 = Refract(d0, -n, 1 / spec.refractive_index);
  const Plane silver = front.Shifted(spec.glass_thickness_mm);
  EXPECT_TRUE(IntersectRay(silver, p1, d1, &s));
  const Eigen::Vector3d p2 = p1 + s * d1;
  const Eigen::Vector3d d2 = d1 - 2 * d1.dot(n) * n;
  EXPECT_TRUE(IntersectRay(front, p2, d2, &s));
  const Eigen::Vector3d p3 = p2 + s * d2;
  const Eigen::Vector3d d3 = Refract(d2, n, spec.refractive_index);
  const Eigen::Vector3d v = X - p3;
  return (v - v.dot(d3) * d3).norm();
}

TEST(VirtualPoint, AgreesWithAnExactSlabTraceAtSteepAndShallowAngles) {
  const MirrorSpec spec = BackSilvered2mm();
  const Eigen::Vector3d n = Eigen::Vector3d(0.3, -0.2, 1).normalized();
  const Plane front{n, 150};
  for (const Eigen::Vector3d& X : {Eigen::Vector3d(45, 25, 10), Eigen::Vector3d(-80, 60, 40),
                                   Eigen::Vector3d(150, -90, 30), Eigen::Vector3d(5, 5, 100)}) {
    const Eigen::Vector3d Xv = VirtualPoint(front, spec, SlabModel::kRefraction, X);
    EXPECT_LT(DistanceToTracedRay(front, spec, X, Xv), 1e-7) << X.transpose();
    // And it is not the plain reflection at t_g/n_g (the test can fail).
    const Eigen::Vector3d plain = ReflectPoint(front.Shifted(2 / 1.52), X);
    EXPECT_GT(DistanceToTracedRay(front, spec, X, plain), 1e-4) << X.transpose();
  }
}

TEST(MirrorFrontSurface, LiesBoardThicknessBehindTheBoardFacingAway) {
  const MirrorSpec spec = BackSilvered2mm();
  // Board z towards the camera (a flipped pose): the plane must still face away.
  const RigidTransform T(Eigen::AngleAxisd(Deg(170), Eigen::Vector3d::UnitX()).toRotationMatrix(),
                         {10, -5, 150});
  const Plane p = MirrorFrontSurface(T, spec);
  EXPECT_GT(p.normal.dot(T.translation()), 0);
  EXPECT_NEAR(p.SignedDistance(T.translation()), -spec.board_thickness_mm, 1e-12);
}

// R = S R_v D, t = S t_v + 2 d n on exact data: PnP on the reflected
// corners labelled with their physical ids returns a proper pose, and
// unmirroring it recovers the board. Without D the result is improper.
TEST(UnmirrorPose, RecoversTheBoardFromPnPOnPhysicallyLabelledReflections) {
  const LensModel lens = NeedlePaperCamera();
  const ChessboardGrid grid{4, 4, 10};
  const RigidTransform truth = test::TrueTransducerBoardPose(grid);
  const Plane mirror{Eigen::Vector3d(0.15, 0.1, 1).normalized(), 150};
  std::vector<Eigen::Vector2d> px;
  for (const Eigen::Vector3d& p : grid.ObjectPoints()) {
    px.push_back(lens.Project(ReflectPoint(mirror, truth * p)));
  }
  const auto T_v = EstimateBoardPose(lens, grid, px);
  ASSERT_TRUE(T_v);
  EXPECT_NEAR(T_v->rotation().determinant(), 1.0, 1e-9);
  const RigidTransform T = UnmirrorPose(mirror, *T_v);
  const TransformError e = CompareTransforms(T, truth);
  EXPECT_LT(e.rotation_rad, 1e-7);
  EXPECT_LT(e.translation_mm, 1e-5);
  const Eigen::Matrix3d without_D = ReflectionMatrix(mirror.normal) * T_v->rotation();
  EXPECT_NEAR(without_D.determinant(), -1.0, 1e-9);
}

}  // namespace
}  // namespace calbench
