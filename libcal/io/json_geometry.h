// Matrices and rigid transforms in the project's JSON documents and
// fixtures: row-major nested arrays, read with errors that name the file and
// the element (JsonNode).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <nlohmann/json.hpp>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/io/document_error.h"

namespace calbench {

// A rows x cols matrix stored as `rows` arrays of `cols` numbers.
Eigen::MatrixXd ReadMatrix(const JsonNode& node, std::size_t rows, std::size_t cols);
nlohmann::json MatrixToJson(const Eigen::MatrixXd& m);

// How far a stored rotation block may be from a rotation: files carry ~9
// significant digits, so 1e-6 accepts every honest file and refuses a
// matrix that is not a rotation (a transposed or scaled one).
inline constexpr double kRotationTolerance = 1e-6;

// A row-major 4x4 rigid transform: the last row exactly 0 0 0 1, the
// rotation block with R^T R = I and det R = +1 to kRotationTolerance. The
// numbers are kept as stored, so a document read back equals the one
// written (within the tolerance a rotation is one for every use here).
RigidTransform ReadRigidTransform(const JsonNode& node);

// The bench files' pose: {"rotation_vector": [3 numbers, rad, |r| <= 7],
// "translation": [3 numbers, mm, within +-1e5]} and nothing else.
RigidTransform ReadRotationVectorPose(const JsonNode& node);

}  // namespace calbench
