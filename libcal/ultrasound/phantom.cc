#include "libcal/ultrasound/phantom.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numbers>
#include <set>
#include <string_view>

#include "libcal/io/document_error.h"
#include "libcal/io/json_geometry.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// Plausible ranges: wide enough for any printed phantom, narrow enough that a
// unit slip (m for mm, rad for deg) is refused where it is written.
constexpr double kMaxCoordinateMm = 1000;
constexpr double kMaxOffsetToleranceMm = 5;
constexpr double kMaxAngleToleranceDeg = 5;
constexpr double kUnitNormalTolerance = 1e-6;  // files carry ~9 digits
constexpr double kOnPlaneToleranceMm = 1e-3;
constexpr double kMinFaceAreaMm2 = 1;
constexpr std::size_t kMaxPolygonVertices = 64;

constexpr std::array<PhantomTargetKind, 3> kTargetKinds = {
    PhantomTargetKind::kChessboard, PhantomTargetKind::kAprilGrid, PhantomTargetKind::kTrackerFrame};

double Radians(double deg) { return deg * std::numbers::pi / 180.0; }

Eigen::Vector3d ReadPoint(const JsonNode& node) {
  node.ArraySize(3);
  Eigen::Vector3d p;
  for (std::size_t i = 0; i < 3; ++i) {
    p[long(i)] = node.At(i).NumberIn(-kMaxCoordinateMm, kMaxCoordinateMm, "a coordinate in mm");
  }
  return p;
}

// A rigid transform (json_geometry.h) whose translation is within the
// phantom's coordinate range.
RigidTransform ReadPhantomTransform(const JsonNode& node) {
  const RigidTransform T = ReadRigidTransform(node);
  if (T.translation().cwiseAbs().maxCoeff() > kMaxCoordinateMm) {
    node.FailExpected("a rigid transform with its translation within +-" + std::to_string(int(kMaxCoordinateMm)) +
                      " mm");
  }
  return T;
}

PhantomTarget ReadTarget(const JsonNode& node) {
  CheckMembers(node, {"kind", "target_id", "T_phantom_target"});
  PhantomTarget target;
  const JsonNode kind = node.At("kind");
  const std::string text = kind.String();
  const auto known = std::find_if(kTargetKinds.begin(), kTargetKinds.end(),
                                  [&](PhantomTargetKind k) { return ToString(k) == text; });
  if (known == kTargetKinds.end()) kind.FailExpected("\"chessboard\", \"aprilgrid\" or \"tracker-frame\"");
  target.kind = *known;
  target.id = node.At("target_id").NonEmptyString();
  target.T_phantom_target = ReadPhantomTransform(node.At("T_phantom_target"));
  return target;
}

// The polygon's vector area (Newell): its direction is the normal the
// winding implies, its length the area.
Eigen::Vector3d VectorArea(const std::vector<Eigen::Vector3d>& polygon) {
  Eigen::Vector3d area = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < polygon.size(); ++i) {
    area += polygon[i].cross(polygon[(i + 1) % polygon.size()]);
  }
  return area / 2;
}

void CheckPolygon(const JsonNode& node, const PhantomFace& face) {
  for (std::size_t i = 0; i < face.polygon.size(); ++i) {
    const double off = face.plane.SignedDistance(face.polygon[i]);
    if (std::abs(off) > kOnPlaneToleranceMm) {
      node.At(i).Fail("vertex " + std::to_string(off) + " mm off the face's plane (at most " +
                      std::to_string(kOnPlaneToleranceMm) + " mm)");
    }
  }
  const Eigen::Vector3d area = VectorArea(face.polygon);
  if (!(area.dot(face.plane.normal) >= kMinFaceAreaMm2)) {
    node.Fail(area.norm() < kMinFaceAreaMm2
                  ? "the polygon encloses less than 1 mm^2"
                  : "the polygon winds clockwise seen from the normal's side (counter-clockwise "
                    "expected; or is the normal flipped? it must point into the water)");
  }
  // Convex: every turn is to the left seen from the normal's side.
  const std::size_t n = face.polygon.size();
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d e0 = face.polygon[(i + 1) % n] - face.polygon[i];
    const Eigen::Vector3d e1 = face.polygon[(i + 2) % n] - face.polygon[(i + 1) % n];
    if (e0.cross(e1).dot(face.plane.normal) <= 0) {
      node.At((i + 1) % n).Fail("the polygon is not strictly convex at this vertex");
    }
  }
}

PhantomFace ReadFace(const JsonNode& node) {
  CheckMembers(node, {"name", "normal", "offset", "polygon", "tolerance"});
  PhantomFace face;
  face.name = node.At("name").NonEmptyString();
  const JsonNode normal = node.At("normal");
  const Eigen::Vector3d n = ReadPoint(normal);
  if (!(std::abs(n.norm() - 1) <= kUnitNormalTolerance)) {
    normal.FailExpected("a unit normal (length 1 within 1e-6), got length " + std::to_string(n.norm()));
  }
  face.plane = {n.normalized(),
                node.At("offset").NumberIn(-kMaxCoordinateMm, kMaxCoordinateMm, "an offset in mm")};
  const JsonNode polygon = node.At("polygon");
  const std::size_t vertices = polygon.ArraySize();
  if (vertices < 3 || vertices > kMaxPolygonVertices) {
    polygon.FailExpected("a polygon of 3 .. " + std::to_string(kMaxPolygonVertices) + " vertices");
  }
  for (std::size_t i = 0; i < vertices; ++i) face.polygon.push_back(ReadPoint(polygon.At(i)));
  CheckPolygon(polygon, face);
  const JsonNode tolerance = node.At("tolerance");
  CheckMembers(tolerance, {"offset_mm", "angle_deg"});
  face.offset_tolerance_mm =
      tolerance.At("offset_mm").NumberIn(0, kMaxOffsetToleranceMm, "an offset tolerance in mm");
  face.angle_tolerance_rad = Radians(
      tolerance.At("angle_deg").NumberIn(0, kMaxAngleToleranceDeg, "an angle tolerance in deg"));
  return face;
}

// Two faces in one plane (within their tolerances) give the solver the same
// constraint twice and cannot be told apart in an image: a copy-and-paste
// slip in the file.
void CheckDistinct(const JsonNode& faces_node, const std::vector<PhantomFace>& faces) {
  for (std::size_t j = 0; j < faces.size(); ++j) {
    for (std::size_t i = 0; i < j; ++i) {
      const PhantomFace& a = faces[i];
      const PhantomFace& b = faces[j];
      if (a.name == b.name) {
        faces_node.At(j).At("name").Fail("face name \"" + b.name + "\" is already used by face " +
                                         std::to_string(i));
      }
      const double angle = std::acos(std::clamp(std::abs(a.plane.normal.dot(b.plane.normal)), 0.0, 1.0));
      const double distance = std::abs(a.plane.SignedDistance(FaceCentroid(b)));
      if (angle <= a.angle_tolerance_rad + b.angle_tolerance_rad &&
          distance <= a.offset_tolerance_mm + b.offset_tolerance_mm) {
        faces_node.At(j).Fail("face \"" + b.name + "\" lies in the plane of face " + std::to_string(i) +
                              " (\"" + a.name + "\") within their tolerances: a duplicate face");
      }
    }
  }
}

}  // namespace

Phantom ParsePhantom(const Json& json, const fs::path& file) {
  const JsonNode root(json, file.string());
  CheckMembers(root, {"id", "kind", "units", "description", "notes", "tracked_target",
                      "T_phantom_array_nominal", "faces"});
  const JsonNode kind = root.At("kind");
  if (kind.String() != "multiwedge-phantom") kind.FailExpected("\"multiwedge-phantom\"");
  const JsonNode units = root.At("units");
  if (units.value() != Json{{"length", "mm"}}) units.FailExpected("exactly {\"length\": \"mm\"}");
  Phantom phantom;
  const JsonNode id = root.At("id");
  phantom.id = id.NonEmptyString();
  if (phantom.id != file.stem().string()) {
    id.FailExpected("the file name without .json, \"" + file.stem().string() + "\"");
  }
  phantom.description = root.At("description").NonEmptyString();
  if (auto notes = root.Find("notes")) notes->String();
  phantom.target = ReadTarget(root.At("tracked_target"));
  if (auto pose = root.Find("T_phantom_array_nominal")) phantom.T_phantom_array_nominal = ReadPhantomTransform(*pose);
  const JsonNode faces = root.At("faces");
  const std::size_t count = faces.ArraySize();
  if (count < std::size_t(kMinPhantomFaces) || count > std::size_t(kMaxPhantomFaces)) {
    faces.FailExpected(std::to_string(kMinPhantomFaces) + " .. " + std::to_string(kMaxPhantomFaces) +
                       " faces, got " + std::to_string(count));
  }
  for (std::size_t i = 0; i < count; ++i) phantom.faces.push_back(ReadFace(faces.At(i)));
  CheckDistinct(faces, phantom.faces);
  return phantom;
}

Phantom LoadPhantom(const fs::path& file) { return ParsePhantom(ReadJsonFile(file.string()), file); }

std::string ToString(PhantomTargetKind kind) {
  switch (kind) {
    case PhantomTargetKind::kChessboard: return "chessboard";
    case PhantomTargetKind::kAprilGrid: return "aprilgrid";
    case PhantomTargetKind::kTrackerFrame: return "tracker-frame";
  }
  return "unknown";
}

Plane TransformPlane(const RigidTransform& T_b_a, const Plane& plane_a) {
  const Eigen::Vector3d n_b = T_b_a.rotation() * plane_a.normal;
  return {n_b, plane_a.offset + n_b.dot(T_b_a.translation())};
}

std::vector<Plane> FacePlanesIn(const Phantom& phantom, const RigidTransform& T_frame_phantom) {
  std::vector<Plane> planes;
  for (const PhantomFace& face : phantom.faces) planes.push_back(TransformPlane(T_frame_phantom, face.plane));
  return planes;
}

Eigen::Vector3d FaceCentroid(const PhantomFace& face) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& v : face.polygon) sum += v;
  return sum / double(face.polygon.size());
}

double SignedDistanceInFace(const PhantomFace& face, const Eigen::Vector3d& point) {
  const Eigen::Vector3d& n = face.plane.normal;
  const Eigen::Vector3d p = point - face.plane.SignedDistance(point) * n;
  double inside = std::numeric_limits<double>::infinity();
  const std::size_t count = face.polygon.size();
  for (std::size_t i = 0; i < count; ++i) {
    const Eigen::Vector3d edge = face.polygon[(i + 1) % count] - face.polygon[i];
    const Eigen::Vector3d inward = n.cross(edge).normalized();  // counter-clockwise winding
    inside = std::min(inside, inward.dot(p - face.polygon[i]));
  }
  return inside;
}

}  // namespace calbench
