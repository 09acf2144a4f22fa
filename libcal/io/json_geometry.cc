#include "libcal/io/json_geometry.h"

#include <cmath>
#include <sstream>
#include <string>

namespace calbench {

namespace {

std::string Format(double x) {
  std::ostringstream s;
  s.precision(3);
  s << x;
  return s.str();
}

}  // namespace

Eigen::MatrixXd ReadMatrix(const JsonNode& node, std::size_t rows, std::size_t cols) {
  node.ArraySize(rows);
  Eigen::MatrixXd m(rows, cols);
  for (std::size_t r = 0; r < rows; ++r) {
    const JsonNode row = node.At(r);
    row.ArraySize(cols);
    for (std::size_t c = 0; c < cols; ++c) m(Eigen::Index(r), Eigen::Index(c)) = row.At(c).Number();
  }
  return m;
}

nlohmann::json MatrixToJson(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

RigidTransform ReadRigidTransform(const JsonNode& node) {
  const Eigen::Matrix4d m = ReadMatrix(node, 4, 4);
  for (int c = 0; c < 4; ++c) {
    if (m(3, c) != (c == 3 ? 1.0 : 0.0)) {
      node.At(3).At(std::size_t(c)).FailExpected(std::string("exactly ") + (c == 3 ? "1" : "0") +
                                                 " (the last row is 0 0 0 1)");
    }
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (!(orthogonality <= kRotationTolerance) || !(std::abs(det - 1) <= kRotationTolerance)) {
    node.Fail("expected a rotation block with R^T R = I and det R = +1 (tolerance " + Format(kRotationTolerance) +
              "), got max |R^T R - I| = " + Format(orthogonality) + ", det R = " + Format(det));
  }
  return RigidTransform(R, m.topRightCorner<3, 1>());
}

RigidTransform ReadRotationVectorPose(const JsonNode& node) {
  CheckMembers(node, {"rotation_vector", "translation"});
  const JsonNode r = node.At("rotation_vector"), t = node.At("translation");
  r.ArraySize(3);
  t.ArraySize(3);
  Eigen::Vector3d rvec, tvec;
  for (std::size_t i = 0; i < 3; ++i) {
    rvec[long(i)] = r.At(i).NumberIn(-7, 7, "a rotation vector component (rad)");
    tvec[long(i)] = t.At(i).NumberIn(-1e5, 1e5, "a translation in mm");
  }
  return RigidTransform::FromRotationVector(rvec, tvec);
}

}  // namespace calbench
