#include "apps/cal-mirror/inputs.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>

#include "libcal/io/camera_model_reader.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_geometry.h"
#include "libcal/io/fixtures.h"

namespace calbench {
namespace {

// Every read goes through libcal/io's JsonNode, so an error names the file,
// the JSON Pointer and what was expected ("bench.json: /render/seed:
// expected an integer, got string \"1\"").

void CheckKind(const JsonNode& root, const std::string& kind) {
  const JsonNode k = root.At("kind");
  if (k.String() != kind) k.FailExpected("\"" + kind + "\"");
  const JsonNode units = root.At("units");
  if (units.value() != nlohmann::json{{"length", "mm"}}) units.FailExpected("{\"length\": \"mm\"}");
}

std::vector<double> Numbers(const JsonNode& array, std::size_t size) {
  std::vector<double> out;
  for (std::size_t i = 0; i < array.ArraySize(size); ++i) out.push_back(array.At(i).Number());
  return out;
}

// A number within [lo, hi]: a physical quantity of a bench.
double NumberIn(const JsonNode& node, double lo, double hi, const std::string& what) {
  const double x = node.Number();
  if (!(x >= lo && x <= hi)) node.FailExpected(what);
  return x;
}

std::uint64_t Seed(const JsonNode& node) {
  const long long s = node.Integer();
  if (s < 0) node.FailExpected("a seed >= 0");
  return std::uint64_t(s);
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
  return {b.id, {b.inner_cols, b.inner_rows, b.square_size}, b.margin.value_or(0),
          b.square_size_tolerance};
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
  out.board_thickness_tolerance_mm = m.board_thickness_tolerance;
  out.glass_thickness_tolerance_mm = m.glass_thickness_tolerance;
  out.refractive_index_tolerance = m.refractive_index_tolerance;
  ValidateMirrorSpec(out.spec);
  return out;
}

TransducerFixture LoadTransducerFixture(const std::filesystem::path& file) {
  const nlohmann::json j = ReadJsonFile(file.string());
  const JsonNode root(j, file.string());
  CheckMembers(root, {"id", "kind", "units", "description", "notes", "axes", "board_id",
                      "T_transducer_board", "camera_mount_prior"});
  CheckKind(root, "transducer");
  TransducerFixture t;
  t.id = root.At("id").NonEmptyString();
  if (const auto axes = root.Find("axes")) t.axes = ReadFrameAxes(*axes);
  t.board_id = root.At("board_id").NonEmptyString();
  t.T_transducer_board = ReadRigidTransform(root.At("T_transducer_board"));
  if (const auto p = root.Find("camera_mount_prior")) {
    CheckMembers(*p, {"T_transducer_camera", "tolerance_deg"});
    t.T_transducer_camera_prior = ReadRigidTransform(p->At("T_transducer_camera"));
    const JsonNode tolerance = p->At("tolerance_deg");
    t.prior_tolerance_rad = Radians(tolerance.Number());
    if (!(t.prior_tolerance_rad > 0 && t.prior_tolerance_rad < Radians(45))) {
      tolerance.FailExpected("a tolerance in (0, 45) deg: at 45 deg two labellings of the square "
                             "board would both pass");
    }
  }
  return t;
}

MirrorBenchFile LoadMirrorBench(const std::filesystem::path& file) {
  const nlohmann::json j = ReadJsonFile(file.string());
  const JsonNode root(j, file.string());
  CheckMembers(root, {"id", "kind", "units", "description", "notes", "camera", "mirror",
                      "transducer", "T_transducer_camera", "mirror_layout", "mirror_poses",
                      "render"});
  CheckKind(root, "mirror-bench");
  MirrorBenchFile b;
  b.id = root.At("id").NonEmptyString();
  b.camera = root.At("camera").NonEmptyString();
  b.mirror_id = root.At("mirror").NonEmptyString();
  b.transducer_id = root.At("transducer").NonEmptyString();
  b.T_transducer_camera = ReadRigidTransform(root.At("T_transducer_camera"));
  const JsonNode layout = root.At("mirror_layout");
  CheckMembers(layout, {"width", "height", "mirror_board_origin", "reflective_region"});
  b.mirror_width_mm = NumberIn(layout.At("width"), 1, 2000, "a mirror width of 1 .. 2000 mm");
  b.mirror_height_mm = NumberIn(layout.At("height"), 1, 2000, "a mirror height of 1 .. 2000 mm");
  const auto origin = Numbers(layout.At("mirror_board_origin"), 2);
  const auto region = Numbers(layout.At("reflective_region"), 4);
  if (!(region[0] < region[2] && region[1] < region[3])) {
    layout.At("reflective_region").FailExpected("[x0, y0, x1, y1] with x0 < x1 and y0 < y1");
  }
  b.mirror_board_origin_mm = {origin[0], origin[1]};
  b.reflective_region = {region[0], region[1], region[2], region[3]};
  const JsonNode poses = root.At("mirror_poses");
  CheckMembers(poses, {"count", "seed", "min_distance", "max_distance", "min_tilt_deg",
                       "max_roll_deg"});
  b.poses.num_poses = poses.At("count").PositiveInt();
  b.poses.seed = Seed(poses.At("seed"));
  b.poses.min_distance_mm = NumberIn(poses.At("min_distance"), 1, 1e4, "a distance of 1 .. 10000 mm");
  b.poses.max_distance_mm = NumberIn(poses.At("max_distance"), b.poses.min_distance_mm, 1e4,
                                     "a distance from min_distance to 10000 mm");
  b.poses.min_tilt_rad = Radians(NumberIn(poses.At("min_tilt_deg"), 0, 80, "an angle of 0 .. 80 deg"));
  b.poses.max_roll_rad = Radians(NumberIn(poses.At("max_roll_deg"), 0, 180, "an angle of 0 .. 180 deg"));
  const JsonNode render = root.At("render");
  CheckMembers(render, {"samples_per_axis", "blur_sigma_px", "read_noise_grey", "seed"});
  b.render.samples_per_axis = render.At("samples_per_axis").PositiveInt();
  if (b.render.samples_per_axis > 64) render.At("samples_per_axis").FailExpected("1 .. 64 samples");
  b.render.blur_sigma_px = NumberIn(render.At("blur_sigma_px"), 0, 100, "a blur of 0 .. 100 px");
  b.render.read_noise_grey = NumberIn(render.At("read_noise_grey"), 0, 255, "a noise of 0 .. 255 grey levels");
  b.sensor_seed = Seed(render.At("seed"));
  return b;
}

Eigen::Vector3d ParseDirection(const std::string& text, const std::string& what) {
  std::vector<double> v;
  std::string rest = text;
  for (std::size_t pos; !rest.empty(); rest = pos == std::string::npos ? "" : rest.substr(pos + 1)) {
    pos = rest.find(',');
    const std::string item = rest.substr(0, pos);
    std::size_t used = 0;
    double x = 0;
    try {
      x = std::stod(item, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used == 0 || item.find_first_not_of(" ", used) != std::string::npos || !std::isfinite(x)) {
      throw std::runtime_error(what + " " + text + ": expected three numbers X,Y,Z");
    }
    v.push_back(x);
  }
  const Eigen::Vector3d d = v.size() == 3 ? Eigen::Vector3d(v[0], v[1], v[2]) : Eigen::Vector3d::Zero();
  if (v.size() != 3 || !(d.norm() > 0)) {
    throw std::runtime_error(what + " " + text + ": expected a direction X,Y,Z (not all zero)");
  }
  return d.normalized();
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

LensModel LoadCameraModel(const std::filesystem::path& file) {
  const CameraRecord c = ReadCameraModel(file).camera;
  try {
    return LensModel(c.lensmodel, c.intrinsics, {c.imager_size[0], c.imager_size[1]});
  } catch (const std::invalid_argument& e) {  // a model the reader knows but mrcal refuses
    throw DocumentError(file.string(), "", e.what());
  }
}

}  // namespace calbench
