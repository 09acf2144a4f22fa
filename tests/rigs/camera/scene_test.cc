// Scene geometry and textures: corner numbering, extents, print colours,
// the AprilGrid's Kalibr convention checked by libapriltag's own detector,
// and the twin's sampling convention and sensor model.
#include "rigs/camera/scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

#include "libcal/geometry/plane.h"
#include "rigs/camera/simulated_camera.h"
#include "tests/rigs/camera/test_util.h"

namespace calbench {
namespace {

TEST(Chessboard, CornersFollowMrcalAndOpenCvNumbering) {
  const ChessboardPattern b{10, 7, 30.0, 15.0};
  const auto c = CornerPoints(b);
  ASSERT_EQ(c.size(), 70u);
  EXPECT_EQ(c[0], Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(c[1], Eigen::Vector3d(30, 0, 0));
  EXPECT_EQ(c[10], Eigen::Vector3d(0, 30, 0));
  EXPECT_EQ(c[3 * 10 + 7], Eigen::Vector3d(7 * 30, 3 * 30, 0));
  const Rect2 e = Extent(b);
  EXPECT_DOUBLE_EQ(e.x_min, -45);
  EXPECT_DOUBLE_EQ(e.x_max, 10 * 30 + 15);
  EXPECT_DOUBLE_EQ(e.y_max, 7 * 30 + 15);
}

TEST(Chessboard, SquaresAlternateAndTheMarginIsWhite) {
  const ChessboardPattern b{4, 3, 10.0, 5.0};
  EXPECT_TRUE(IsBlack(b, -5, -5));  // the (-x, -y) corner square is black
  EXPECT_FALSE(IsBlack(b, 5, -5));
  EXPECT_TRUE(IsBlack(b, 5, 5));
  EXPECT_FALSE(IsBlack(b, 35, 25));  // last square (3, 2): odd parity, white
  EXPECT_TRUE(IsBlack(b, 35, 15));   // (3, 1)
  EXPECT_FALSE(IsBlack(b, -12, 5));  // margin
  EXPECT_FALSE(IsBlack(b, 5, 32));
}

TEST(AprilGrid, CornersFollowKalibr) {
  const AprilGridPattern g{6, 5, 20.0, 0.3, 0};
  const auto c = CornerPoints(g);
  ASSERT_EQ(c.size(), 4u * 30u);
  // Tag 0: bottom-left, bottom-right, top-right, top-left (y up).
  EXPECT_EQ(c[0], Eigen::Vector3d(0, 0, 0));
  EXPECT_EQ(c[1], Eigen::Vector3d(20, 0, 0));
  EXPECT_EQ(c[2], Eigen::Vector3d(20, 20, 0));
  EXPECT_EQ(c[3], Eigen::Vector3d(0, 20, 0));
  // Tag 7 = column 1, row 1: origin at one pitch (26 mm) along x and y.
  EXPECT_TRUE(c[4 * 7].isApprox(Eigen::Vector3d(26, 26, 0)));
  EXPECT_TRUE(IsBlack(g, 0.5, 0.5));    // black border
  EXPECT_FALSE(IsBlack(g, 22, 10));     // gap
  EXPECT_FALSE(IsBlack(g, -3, 10));     // quiet zone
}

// Renders an AprilGrid seen from its printed front and detects it with
// libapriltag: every tag must be found with its id, and libapriltag's
// corners p[k] must sit on the twin's truth for corner id 4*i+k.
TEST(AprilGrid, LibapriltagReadsTheRenderedGridWithKalibrCornerOrder) {
  const AprilGridPattern g{4, 3, 40.0, 0.3, 0};
  // Camera on the +z side: board x right, y up in the image.
  const Eigen::Matrix3d R = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Rect2 e = Extent(g);
  const Eigen::Vector3d centre(0.5 * (e.x_min + e.x_max), 0.5 * (e.y_min + e.y_max), 0);
  Scene scene;
  scene.AddTarget(g, RigidTransform(R * ExpSO3({0.2, 0.25, 0.1}),
                                    Eigen::Vector3d(0, 0, 700) - R * ExpSO3({0.2, 0.25, 0.1}) * centre));
  SimulatedCamera cam("twin", NeedlePaperCamera());
  cam.SetScene(scene);
  const ImageU8 img = cam.ApplySensor(cam.RenderIrradiance(), 1);
  const TrueCornerViews truth = cam.TrueCorners(0);

  std::unique_ptr<apriltag_family_t, void (*)(apriltag_family_t*)> fam(tag36h11_create(),
                                                                      tag36h11_destroy);
  std::unique_ptr<apriltag_detector_t, void (*)(apriltag_detector_t*)> det(
      apriltag_detector_create(), apriltag_detector_destroy);
  apriltag_detector_add_family(det.get(), fam.get());
  det->quad_decimate = 2;  // libapriltag refines edges at full resolution anyway
  det->nthreads = 1;
  image_u8_t im{img.width, img.height, img.width, const_cast<std::uint8_t*>(img.pixels.data())};
  zarray_t* detections = apriltag_detector_detect(det.get(), &im);
  std::vector<bool> seen(12, false);
  double worst = 0;
  for (int i = 0; i < zarray_size(detections); ++i) {
    apriltag_detection_t* d;
    zarray_get(detections, i, &d);
    ASSERT_GE(d->id, 0);
    ASSERT_LT(d->id, 12);
    seen[std::size_t(d->id)] = true;
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector2d q(d->p[k][0], d->p[k][1]);
      worst = std::max(worst, (q - truth.direct[std::size_t(4 * d->id + k)].pixel).norm());
    }
  }
  apriltag_detections_destroy(detections);
  for (int id = 0; id < 12; ++id) EXPECT_TRUE(seen[std::size_t(id)]) << "tag " << id;
  std::printf("apriltag corners vs truth: worst %.3f px\n", worst);
  EXPECT_LT(worst, 1.0);  // libapriltag's corners are edge-fit, not sub-pixel refined
}

TEST(MirrorGeometry, FirstSurfaceVirtualPointIsThePlaneReflection) {
  Mirror m;
  m.T_camera_mirror = RigidTransform(ExpSO3({0.1, 3.0, 0.2}), {10, -5, 300});
  m.width_mm = m.height_mm = 400;
  const Eigen::Vector3d p = m.T_camera_mirror * Eigen::Vector3d(15, -20, 120);
  const MirrorImage img = ImageInMirror(m, p);
  ASSERT_TRUE(img.valid);
  EXPECT_TRUE(img.virtual_point.isApprox(ReflectPoint(Plane::FromFrameXY(m.T_camera_mirror), p), 1e-12));
  EXPECT_TRUE(img.exit_point.isApprox(img.front_hit, 1e-12));
}

TEST(MirrorGeometry, BackSilveredNormalIncidenceSitsAtTOverN) {
  // Along the normal the apparent silver depth is t / n (paraxial image).
  Mirror m;
  m.T_camera_mirror = RigidTransform(Eigen::Vector3d(1, -1, -1).asDiagonal(), {0, 0, 200});
  m.kind = Mirror::BackSilvered;
  m.glass_thickness_mm = 3;
  m.refractive_index = 1.5;
  const MirrorImage img = ImageInMirror(m, {0, 0, 50});
  ASSERT_TRUE(img.valid);
  EXPECT_NEAR(img.virtual_point.z(), 200 + 150 + 2 * 3 / 1.5, 1e-9);
}

TEST(SimulatedCamera, SamplingIsCentredOnIntegerPixelCoordinates) {
  // A pinhole twin with an inner corner exactly on pixel (640, 480): the
  // irradiance must be point-symmetric about that pixel.
  const LensModel pinhole("LENSMODEL_PINHOLE", {800, 800, 639.5, 479.5}, {1280, 960});
  RenderOptions o;
  o.vignetting_cos_power = 0;
  o.blur_sigma_px = 0.8;
  SimulatedCamera cam("pinhole", pinhole, o);
  Scene s;
  s.AddTarget(ChessboardPattern{10, 7, 30, 30},
              RigidTransform(Eigen::Matrix3d::Identity(), {0.375 - 120, 0.375 - 90, 600}));
  cam.SetScene(s);
  EXPECT_TRUE(cam.TrueCorners(0).direct[34].pixel.isApprox(Eigen::Vector2d(640, 480), 1e-9));
  const ImageF32 im = cam.RenderIrradiance();
  for (int b = -6; b <= 6; ++b)
    for (int a = -6; a <= 6; ++a) EXPECT_NEAR(im.at(640 + a, 480 + b), im.at(640 - a, 480 - b), 1e-3);
  // The corner pixel itself is half black, half white.
  EXPECT_NEAR(im.at(640, 480), 0.5 * (0.08 + 0.92) * 230, 0.5);
}

TEST(SimulatedCamera, BilinearRayLatticeIsSubMillipixelForAStrongLens) {
  // The claim the renderer relies on: rays bilinear between pixel-corner
  // unprojections reproject within 1e-3 px, even for strong distortion.
  const LensModel lens("LENSMODEL_OPENCV8",
                       {800, 800, 639.5, 479.5, -0.3, 0.1, 0.001, -0.0005, -0.01, 0.05, 0.01, 0.0},
                       {1280, 960});
  double worst = 0;
  for (double y = 0.3; y < 960; y += 137.7) {
    for (double x = 0.2; x < 1280; x += 151.3) {
      const double x0 = std::floor(x + 0.5) - 0.5, y0 = std::floor(y + 0.5) - 0.5;
      const double wx = x - x0, wy = y - y0;
      auto ray = [&](double a, double b) { return lens.Unproject(Eigen::Vector2d(a, b)); };
      const Eigen::Vector3d d = (1 - wy) * ((1 - wx) * ray(x0, y0) + wx * ray(x0 + 1, y0)) +
                                wy * ((1 - wx) * ray(x0, y0 + 1) + wx * ray(x0 + 1, y0 + 1));
      worst = std::max(worst, (lens.Project(d) - Eigen::Vector2d(x, y)).norm());
    }
  }
  EXPECT_LT(worst, 1e-3);
}

TEST(SimulatedCamera, SensorNoiseIsDeterministicAndHasTheRequestedSigma) {
  RenderOptions o;
  o.read_noise_sigma = 2.0;
  SimulatedCamera cam("flat", LensModel("LENSMODEL_PINHOLE", {100, 100, 63.5, 47.5}, {128, 96}), o);
  ImageF32 flat(128, 96, 100.25f);
  const ImageU8 a = cam.ApplySensor(flat, 9), b = cam.ApplySensor(flat, 9), c = cam.ApplySensor(flat, 10);
  EXPECT_EQ(a.pixels, b.pixels);
  EXPECT_NE(a.pixels, c.pixels);
  double sum = 0, sum2 = 0;
  for (std::uint8_t v : a.pixels) {
    sum += v;
    sum2 += double(v) * v;
  }
  const double n = double(a.pixels.size()), mean = sum / n;
  EXPECT_NEAR(mean, 100.25, 0.1);
  // Quantisation adds 1/12 grey^2 of variance.
  EXPECT_NEAR(std::sqrt(sum2 / n - mean * mean), std::sqrt(4.0 + 1.0 / 12), 0.1);
}

TEST(SimulatedCamera, GrabCountsFramesAndDrawsFreshNoise) {
  SimulatedCamera cam("twin", LensModel("LENSMODEL_PINHOLE", {100, 100, 63.5, 47.5}, {128, 96}));
  cam.SetScene(Scene{});
  const Frame f0 = cam.Grab(), f1 = cam.Grab();
  EXPECT_EQ(f0.sequence, 0u);
  EXPECT_EQ(f1.sequence, 1u);
  EXPECT_NEAR(f1.timestamp_s - f0.timestamp_s, 1.0 / 30, 1e-12);
  EXPECT_NE(f0.image.pixels, f1.image.pixels);
  EXPECT_EQ(f0.image.width, 128);
  EXPECT_TRUE(cam.active());
}

}  // namespace
}  // namespace calbench
