#include "libcal/ultrasound/volume.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <numbers>

namespace calbench {
namespace {

// A linear field f(p) = a . p + b on an anisotropic grid: trilinear
// interpolation reproduces it exactly anywhere inside.
Volume LinearVolume(const Eigen::Vector3d& a, double b) {
  Volume v = Volume::Zeros({6, 5, 4}, {0.301, 0.386, 0.314}, {-1, 2, 0.5});
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 5; ++j)
      for (int i = 0; i < 6; ++i) v.at(i, j, k) = float(a.dot(v.Position(i, j, k)) + b);
  return v;
}

TEST(VolumeTest, LayoutIsXFastest) {
  Volume v = Volume::Zeros({3, 2, 2}, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero());
  v.at(1, 0, 0) = 1;
  v.at(0, 1, 0) = 2;
  v.at(0, 0, 1) = 3;
  EXPECT_EQ(v.data[1], 1);
  EXPECT_EQ(v.data[3], 2);
  EXPECT_EQ(v.data[6], 3);
  EXPECT_EQ(v.voxel_count(), 12u);
}

TEST(VolumeTest, PositionAndVoxelCoordinatesAreInverse) {
  const Volume v = Volume::Zeros({6, 5, 4}, {0.301, 0.386, 0.314}, {-1, 2, 0.5});
  EXPECT_EQ(v.Position(0, 0, 0), v.origin);
  const Eigen::Vector3d p = v.Position(5, 4, 3);
  EXPECT_NEAR((p - Eigen::Vector3d(-1 + 5 * 0.301, 2 + 4 * 0.386, 0.5 + 3 * 0.314)).norm(), 0, 1e-12);
  EXPECT_NEAR((v.VoxelCoordinates(p) - Eigen::Vector3d(5, 4, 3)).norm(), 0, 1e-12);
  EXPECT_EQ(v.upper_corner(), p);
}

TEST(VolumeTest, SampleIsTrilinearAndZeroOutside) {
  const Eigen::Vector3d a(2, -3, 5);
  const Volume v = LinearVolume(a, 7);
  for (const Eigen::Vector3d& q : {Eigen::Vector3d(-0.7, 2.3, 0.9), Eigen::Vector3d(0.4, 3.1, 1.2),
                                   v.upper_corner(), v.lower_corner()}) {
    ASSERT_TRUE(v.Contains(q));
    EXPECT_NEAR(v.Sample(q), a.dot(q) + 7, 1e-4) << q.transpose();  // float storage
  }
  // At a voxel centre it is the voxel.
  EXPECT_FLOAT_EQ(v.Sample(v.Position(2, 3, 1)), v.at(2, 3, 1));
  const Eigen::Vector3d outside = v.upper_corner() + Eigen::Vector3d(0, 0, 0.01);
  EXPECT_FALSE(v.Contains(outside));
  EXPECT_EQ(v.Sample(outside), 0.f);
  EXPECT_EQ(v.Sample(Eigen::Vector3d(NAN, 0, 0)), 0.f);
}

TEST(VolumeTest, SingleSliceVolumesSample) {
  Volume v = Volume::Zeros({2, 2, 1}, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero());
  v.data = {0, 1, 2, 3};
  EXPECT_FLOAT_EQ(v.Sample({0.5, 0.5, 0}), 1.5f);
}

TEST(VolumeTest, BadGeometryIsANamedError) {
  EXPECT_THROW(Volume::Zeros({0, 1, 1}, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero()), VolumeError);
  EXPECT_THROW(Volume::Zeros({1, 1, 1}, {1, -1, 1}, Eigen::Vector3d::Zero()), VolumeError);
  // 10^12 voxels: refused before allocating.
  try {
    Volume::Zeros({10000, 10000, 10000}, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero(), "scan-7");
    ADD_FAILURE();
  } catch (const VolumeError& e) {
    EXPECT_EQ(e.source(), "scan-7");
    EXPECT_NE(e.detail().find("more than the limit"), std::string::npos) << e.what();
  }
  Volume v = Volume::Zeros({2, 2, 2}, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero());
  v.data.pop_back();
  EXPECT_THROW(CheckVolume(v, "v"), VolumeError);
}

TEST(VolumeTest, LineEntryIsWhereTheAxisEntersTheBox) {
  const Volume v = Volume::Zeros({11, 11, 11}, Eigen::Vector3d::Ones(), Eigen::Vector3d::Zero());
  // Along +x from outside: enters at x = 0.
  auto e = LineEntry(v, {-5, 3, 4}, {2, 0, 0});
  ASSERT_TRUE(e);
  EXPECT_NEAR((*e - Eigen::Vector3d(0, 3, 4)).norm(), 0, 1e-12);
  // The same line from a point inside, going along -x: enters at x = 10.
  e = LineEntry(v, {5, 3, 4}, {-1, 0, 0});
  ASSERT_TRUE(e);
  EXPECT_NEAR((*e - Eigen::Vector3d(10, 3, 4)).norm(), 0, 1e-12);
  // Diagonal: enters through the z = 0 face first.
  e = LineEntry(v, {5, 5, 5}, {0.1, 0.2, 1});
  ASSERT_TRUE(e);
  EXPECT_NEAR((*e - Eigen::Vector3d(4.5, 4, 0)).norm(), 0, 1e-12);
  EXPECT_FALSE(LineEntry(v, {-1, -1, 20}, {1, 0, 0}));
  EXPECT_FALSE(LineEntry(v, {5, 5, 5}, {0, 0, 0}));
}

TEST(VolumeTest, FrameAFollowsThePaper) {
  const Volume v = Volume::Zeros({101, 41, 101}, {0.5, 0.5, 0.5}, {-25, -10, 0});
  const Eigen::Vector3d apex(0, 0, 0);
  // A shaft at depth 30 along +x, tilted 30 deg down: enters at x = -25.
  const Eigen::Vector3d d(std::cos(0.5), 0, std::sin(0.5));
  const Eigen::Vector3d p(0, 1, 30);
  const auto A = ShaftFrameA(v, apex, p, d);
  ASSERT_TRUE(A);
  const Eigen::Matrix3d& R = A->rotation();
  EXPECT_NEAR((R.col(2) - d).norm(), 0, 1e-12);
  EXPECT_NEAR(R.determinant(), 1, 1e-12);
  EXPECT_NEAR(A->translation().x(), -25, 1e-9);
  // The origin is on the axis.
  const Eigen::Vector3d o = A->translation() - p;
  EXPECT_NEAR((o - d * d.dot(o)).norm(), 0, 1e-9);
  // y_A points from the axis towards the apex, in the plane of z_A and the apex.
  const Eigen::Vector3d to_apex = apex - A->translation();
  EXPECT_GT(R.col(1).dot(to_apex), 0);
  EXPECT_NEAR(R.col(0).dot(to_apex), 0, 1e-9);
  // The axis through the apex has no frame A.
  EXPECT_FALSE(ShaftFrameA(v, apex, {0, 0, 10}, {0, 0, 1}));
}

TEST(VolumeTest, RollShiftInvertsTheMarkerTransform) {
  for (double theta : {0.0, 1.0, 3.5, 6.2}) {
    const RollShift rs = MarkerRollShift(MarkerTransformInA(theta, -4.25));
    EXPECT_NEAR(rs.theta, theta, 1e-12);
    EXPECT_NEAR(rs.t, -4.25, 1e-12);
  }
  EXPECT_NEAR(MarkerRollShift(MarkerTransformInA(-0.5, 0)).theta, 2 * std::numbers::pi - 0.5, 1e-12);
}

TEST(VolumeTest, FilesRoundTripAndNameTheirErrors) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("calbench-volume-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  Volume v = LinearVolume({1, 2, 3}, 100);
  WriteVolumeFile(v, (dir / "v.mha").string(), VolumeFileType::kFloat);
  const Volume back = ReadVolumeFile((dir / "v.mha").string());
  EXPECT_EQ(back.size, v.size);
  EXPECT_EQ(back.spacing, v.spacing);
  EXPECT_EQ(back.origin, v.origin);
  EXPECT_EQ(back.data, v.data);
  WriteVolumeFile(v, (dir / "v.mhd").string());  // uchar: rounded
  const Volume u = ReadVolumeFile((dir / "v.mhd").string());
  for (std::size_t n = 0; n < v.data.size(); ++n) EXPECT_EQ(u.data[n], std::round(v.data[n]));
  {
    std::ofstream(dir / "bad.mha") << "NDims = 3\nDimSize = 4 4 4\nElementType = MET_UCHAR\nElementDataFile = LOCAL\nxy";
  }
  try {
    ReadVolumeFile((dir / "bad.mha").string());
    ADD_FAILURE();
  } catch (const VolumeError& e) {
    EXPECT_NE(e.source().find("bad.mha"), std::string::npos);
    EXPECT_NE(e.detail().find("truncated"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace calbench
