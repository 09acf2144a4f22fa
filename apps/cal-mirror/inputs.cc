#include "apps/cal-mirror/inputs.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <numbers>
#include <set>
#include <stdexcept>

#include "libcal/io/calibration_document.h"
#include "libcal/io/fixtures.h"

namespace calbench {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::filesystem::path& file, const std::string& what) {
  throw std::runtime_error(file.string() + ": " + what);
}

json ReadJson(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) Fail(file, "cannot be read");
  try {
    return json::parse(in);
  } catch (const json::exception& e) {
    Fail(file, std::string("is not valid JSON (") + e.what() + ")");
  }
}

// Unknown members are errors, as in libcal/io's fixtures: a typo must not
// silently fall back to a default.
void CheckMembers(const std::filesystem::path& file, const json& j,
                  const std::set<std::string>& allowed, const std::string& where = "") {
  if (!j.is_object()) Fail(file, where + " must be an object");
  for (const auto& [key, value] : j.items()) {
    if (!allowed.count(key)) Fail(file, "unknown member '" + where + key + "'");
  }
}

const json& Member(const std::filesystem::path& file, const json& j, const std::string& key) {
  if (!j.contains(key)) Fail(file, "missing member '" + key + "'");
  return j.at(key);
}

double Number(const std::filesystem::path& file, const json& j, const std::string& key) {
  const json& v = Member(file, j, key);
  if (!v.is_number()) Fail(file, "'" + key + "' must be a number");
  return v.get<double>();
}

std::string Text(const std::filesystem::path& file, const json& j, const std::string& key) {
  const json& v = Member(file, j, key);
  if (!v.is_string()) Fail(file, "'" + key + "' must be a string");
  return v.get<std::string>();
}

void CheckKind(const std::filesystem::path& file, const json& j, const std::string& kind) {
  if (Text(file, j, "kind") != kind) Fail(file, "'kind' must be \"" + kind + "\"");
  if (Member(file, j, "units") != json{{"length", "mm"}}) {
    Fail(file, "'units' must be {\"length\": \"mm\"}");
  }
}

// A row-major 4x4 rigid transform; the rotation must be orthonormal to 1e-6
// (files carry ~9 digits) and is re-orthonormalised.
RigidTransform Transform(const std::filesystem::path& file, const json& j, const std::string& key) {
  const json& m = Member(file, j, key);
  Eigen::Matrix4d M;
  if (!m.is_array() || m.size() != 4) Fail(file, "'" + key + "' must be a 4x4 matrix");
  for (int r = 0; r < 4; ++r) {
    if (!m[std::size_t(r)].is_array() || m[std::size_t(r)].size() != 4) {
      Fail(file, "'" + key + "' must be a 4x4 matrix");
    }
    for (int c = 0; c < 4; ++c) M(r, c) = m[std::size_t(r)][std::size_t(c)].get<double>();
  }
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      std::abs(R.determinant() - 1) > 1e-6 ||
      (M.row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() > 0) {
    Fail(file, "'" + key + "' is not a rigid transform (orthonormal rotation, last row 0 0 0 1)");
  }
  return {ProjectToSO3(R), M.topRightCorner<3, 1>()};
}

double Radians(double deg) { return deg * std::numbers::pi / 180.0; }

}  // namespace

std::filesystem::path ResolveFixtureArg(const std::filesystem::path& fixtures_root,
                                        const std::string& folder, const std::string& arg) {
  if (std::filesystem::is_regular_file(arg)) return arg;
  const std::filesystem::path p = fixtures_root / folder / (arg + ".json");
  if (!std::filesystem::is_regular_file(p)) {
    throw std::runtime_error("'" + arg + "' is neither a file nor a fixture id (looked for " +
                             p.string() + ")");
  }
  return p;
}

GridFixture LoadGridFixture(const std::filesystem::path& file) {
  const Chessboard b = LoadChessboard(file);
  return {b.id, {b.inner_cols, b.inner_rows, b.square_size}, b.margin.value_or(0)};
}

MirrorFixtureSpec LoadMirrorFixture(const std::filesystem::path& file) {
  const MirrorFixture m = LoadMirror(file);
  MirrorFixtureSpec out;
  out.id = m.id;
  out.board_id = m.board_id;
  out.spec.surface = m.kind == MirrorKind::kBackSilvered ? MirrorSurface::kBackSilvered
                                                          : MirrorSurface::kFirstSurface;
  out.spec.glass_thickness_mm = m.glass_thickness.value_or(0);
  out.spec.refractive_index = m.refractive_index.value_or(1.0);
  out.spec.board_thickness_mm = m.board_thickness;
  ValidateMirrorSpec(out.spec);
  return out;
}

TransducerFixture LoadTransducerFixture(const std::filesystem::path& file) {
  const json j = ReadJson(file);
  CheckMembers(file, j, {"id", "kind", "units", "description", "notes", "board_id",
                         "T_transducer_board", "camera_mount_prior"});
  CheckKind(file, j, "transducer");
  TransducerFixture t;
  t.id = Text(file, j, "id");
  t.board_id = Text(file, j, "board_id");
  t.T_transducer_board = Transform(file, j, "T_transducer_board");
  if (j.contains("camera_mount_prior")) {
    const json& p = j.at("camera_mount_prior");
    CheckMembers(file, p, {"T_transducer_camera", "tolerance_deg"}, "camera_mount_prior/");
    t.T_transducer_camera_prior = Transform(file, p, "T_transducer_camera");
    t.prior_tolerance_rad = Radians(Number(file, p, "tolerance_deg"));
    if (!(t.prior_tolerance_rad > 0 && t.prior_tolerance_rad < Radians(45))) {
      Fail(file, "camera_mount_prior/tolerance_deg must be in (0, 45): at 45 deg two labellings "
                 "of the square board would both pass");
    }
  }
  return t;
}

MirrorBenchFile LoadMirrorBench(const std::filesystem::path& file) {
  const json j = ReadJson(file);
  CheckMembers(file, j, {"id", "kind", "units", "description", "notes", "camera", "mirror",
                         "transducer", "T_transducer_camera", "mirror_layout", "mirror_poses",
                         "render"});
  CheckKind(file, j, "mirror-bench");
  MirrorBenchFile b;
  b.id = Text(file, j, "id");
  b.camera = Text(file, j, "camera");
  b.mirror_id = Text(file, j, "mirror");
  b.transducer_id = Text(file, j, "transducer");
  b.T_transducer_camera = Transform(file, j, "T_transducer_camera");
  const json& layout = Member(file, j, "mirror_layout");
  CheckMembers(file, layout, {"width", "height", "mirror_board_origin", "reflective_region"},
               "mirror_layout/");
  b.mirror_width_mm = Number(file, layout, "width");
  b.mirror_height_mm = Number(file, layout, "height");
  const auto origin = Member(file, layout, "mirror_board_origin").get<std::vector<double>>();
  const auto region = Member(file, layout, "reflective_region").get<std::vector<double>>();
  if (origin.size() != 2 || region.size() != 4) {
    Fail(file, "mirror_layout: mirror_board_origin is [x, y], reflective_region [x0, y0, x1, y1]");
  }
  b.mirror_board_origin_mm = {origin[0], origin[1]};
  b.reflective_region = {region[0], region[1], region[2], region[3]};
  const json& poses = Member(file, j, "mirror_poses");
  CheckMembers(file, poses, {"count", "seed", "min_distance", "max_distance", "min_tilt_deg",
                             "max_roll_deg"}, "mirror_poses/");
  b.poses.num_poses = int(Number(file, poses, "count"));
  b.poses.seed = std::uint64_t(Number(file, poses, "seed"));
  b.poses.min_distance_mm = Number(file, poses, "min_distance");
  b.poses.max_distance_mm = Number(file, poses, "max_distance");
  b.poses.min_tilt_rad = Radians(Number(file, poses, "min_tilt_deg"));
  b.poses.max_roll_rad = Radians(Number(file, poses, "max_roll_deg"));
  const json& render = Member(file, j, "render");
  CheckMembers(file, render, {"samples_per_axis", "blur_sigma_px", "read_noise_grey", "seed"},
               "render/");
  b.render.samples_per_axis = int(Number(file, render, "samples_per_axis"));
  b.render.blur_sigma_px = Number(file, render, "blur_sigma_px");
  b.render.read_noise_grey = Number(file, render, "read_noise_grey");
  b.sensor_seed = std::uint64_t(Number(file, render, "seed"));
  return b;
}

MirrorRig MakeBenchRig(const MirrorBenchFile& bench, const MirrorSetup& setup,
                       const TransducerFixture& transducer) {
  MirrorRig rig;
  rig.T_camera_transducerboard = bench.T_transducer_camera.inverse() * transducer.T_transducer_board;
  rig.mirror_board = setup.mirror_board;
  rig.transducer_board = setup.transducer_board;
  rig.mirror = setup.mirror;
  rig.mirror_width_mm = bench.mirror_width_mm;
  rig.mirror_height_mm = bench.mirror_height_mm;
  rig.mirror_board_origin_mm = bench.mirror_board_origin_mm;
  rig.reflective_region = bench.reflective_region;
  return rig;
}

LensModel LoadCameraModel(const std::filesystem::path& document) {
  const CalibrationDocument doc = ReadDocument(document);
  if (doc.cameras.empty()) Fail(document, "has no camera");
  const auto& c = doc.cameras.front();
  return LensModel(c.lensmodel, c.intrinsics, {c.imager_size[0], c.imager_size[1]});
}

}  // namespace calbench
