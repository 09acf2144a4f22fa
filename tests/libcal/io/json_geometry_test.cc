#include "libcal/io/json_geometry.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <string>

namespace calbench {
namespace {

nlohmann::json Rows(const Eigen::Matrix4d& m) { return MatrixToJson(m); }

Eigen::Matrix4d SomeRigid() {
  Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
  m.topLeftCorner<3, 3>() = Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  m.topRightCorner<3, 1>() << 10, -20, 30;
  return m;
}

// The detail of the error reading `j` as a rigid transform ("" if none).
std::string RigidError(const nlohmann::json& j) {
  try {
    ReadRigidTransform(JsonNode(j, "t.json", "/T"));
  } catch (const DocumentError& e) {
    return std::string(e.what());
  }
  return "";
}

TEST(JsonGeometry, MatrixRoundTripIsExact) {
  Eigen::MatrixXd m(2, 3);
  m << 1, 2.5, -3, 1e-17, 4, 1.0 / 3;
  const nlohmann::json j = MatrixToJson(m);
  EXPECT_EQ(ReadMatrix(JsonNode(j, "m.json"), 2, 3), m);
}

TEST(JsonGeometry, ReadsARigidTransformStoredAtNineDigits) {
  const Eigen::Matrix4d m = SomeRigid();
  Eigen::Matrix4d rounded = m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) rounded(r, c) = std::round(m(r, c) * 1e9) / 1e9;
  const RigidTransform T = ReadRigidTransform(JsonNode(Rows(rounded), "t.json"));
  // Accepted, and kept exactly as stored (a document reads back as written).
  EXPECT_EQ(T.rotation(), Eigen::Matrix3d(rounded.topLeftCorner<3, 3>()));
  EXPECT_EQ(T.translation(), Eigen::Vector3d(m.topRightCorner<3, 1>()));
}

TEST(JsonGeometry, RefusesWhatIsNotARigidTransformNamingTheElement) {
  Eigen::Matrix4d scaled = SomeRigid();
  scaled.topLeftCorner<3, 3>() *= 1.01;  // a scale, not a rotation
  EXPECT_NE(RigidError(Rows(scaled)).find("rotation block"), std::string::npos) << RigidError(Rows(scaled));
  EXPECT_NE(RigidError(Rows(scaled)).find("t.json"), std::string::npos);

  Eigen::Matrix4d reflected = SomeRigid();
  reflected.col(0) *= -1;  // det -1
  EXPECT_NE(RigidError(Rows(reflected)).find("det R"), std::string::npos);

  Eigen::Matrix4d projective = SomeRigid();
  projective(3, 1) = 1e-3;
  EXPECT_NE(RigidError(Rows(projective)).find("/T/3/1"), std::string::npos) << RigidError(Rows(projective));

  nlohmann::json three_rows = Rows(SomeRigid());
  three_rows.erase(3);
  EXPECT_NE(RigidError(three_rows), "");
}

// The bench files' pose: the rotation vector and translation as given, and
// a typo, a missing member or an out-of-range number named by its pointer.
TEST(JsonGeometry, ReadsARotationVectorPoseAndNamesWhatIsWrong) {
  const nlohmann::json j = {{"rotation_vector", {0.1, -0.2, 0.3}}, {"translation", {1, 2, -3}}};
  const RigidTransform T = ReadRotationVectorPose(JsonNode(j, "b.json", "/T"));
  EXPECT_LT((T.translation() - Eigen::Vector3d(1, 2, -3)).norm(), 1e-15);
  EXPECT_NEAR(Eigen::AngleAxisd(T.rotation()).angle(), Eigen::Vector3d(0.1, -0.2, 0.3).norm(), 1e-12);
  const auto error = [](nlohmann::json bad) {
    try {
      ReadRotationVectorPose(JsonNode(bad, "b.json", "/T"));
    } catch (const DocumentError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  nlohmann::json typo = j;
  typo["translaton"] = typo["translation"];
  EXPECT_NE(error(typo).find("/T/translaton"), std::string::npos) << error(typo);
  EXPECT_NE(error(typo).find("unexpected member"), std::string::npos);
  nlohmann::json missing = j;
  missing.erase("translation");
  EXPECT_NE(error(missing).find("translation"), std::string::npos) << error(missing);
  nlohmann::json far = j;
  far["rotation_vector"][1] = 8.0;
  EXPECT_NE(error(far).find("/T/rotation_vector/1"), std::string::npos) << error(far);
}

}  // namespace
}  // namespace calbench
