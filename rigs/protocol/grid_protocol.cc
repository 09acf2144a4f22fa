#include "rigs/protocol/grid_protocol.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <sstream>

#include "libcal/camera/detection.h"
#include "libcal/camera/opencv_api.h"
#include "libcal/chain/evaluation.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_geometry.h"
#include "rigs/motion/noise.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/needle_bench.h"

namespace calbench::rigs {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {
constexpr double kDeg = std::numbers::pi / 180;
constexpr const char* kGrid = "grid";
}  // namespace

// ---------------------------------------------------------------- parameters

json ToJson(const GridParams& p) {
  json holes = json::array();
  for (const auto& [r, c] : p.holes) holes.push_back({r, c});
  return {{"holes", holes},
          {"dwell_s", p.dwell_s},
          {"placement_sigma_mm", p.placement_sigma_mm},
          {"placement_seed", p.placement_seed},
          {"sensor_noise", p.sensor_noise}};
}

GridParams GridParamsFromJson(const json& j) {
  const auto bad = [&](const char* key, const char* expected) {
    throw std::invalid_argument(std::string("grid parameters: \"") + key + "\" " +
                                (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") + " (expected " +
                                expected + ")");
  };
  if (!j.is_object()) throw std::invalid_argument("grid parameters: expected an object");
  GridParams p;
  const json& holes = j.value("holes", json::array());
  if (!holes.is_array()) bad("holes", "an array of [row, col] (empty: every hole)");
  for (const json& h : holes) {
    if (!h.is_array() || h.size() != 2 || !h[0].is_number_integer() || !h[1].is_number_integer())
      bad("holes", "an array of [row, col] integer pairs");
    p.holes.push_back({h[0].get<int>(), h[1].get<int>()});
  }
  const auto number = [&](const char* key, double lo, double hi, const char* expected) {
    if (!j.contains(key) || !j.at(key).is_number() || !(j.at(key).get<double>() >= lo) ||
        !(j.at(key).get<double>() <= hi))
      bad(key, expected);
    return j.at(key).get<double>();
  };
  p.dwell_s = number("dwell_s", 0, 60, "a settle time in [0, 60] s");
  p.placement_sigma_mm = number("placement_sigma_mm", 0, 5, "a placement error (1 sigma) in [0, 5] mm");
  if (!j.contains("placement_seed") || !j.at("placement_seed").is_number_integer() ||
      j.at("placement_seed").get<long long>() < 0)
    bad("placement_seed", "a seed >= 0");
  p.placement_seed = j.at("placement_seed").get<std::uint64_t>();
  if (!j.contains("sensor_noise") || !j.at("sensor_noise").is_boolean()) bad("sensor_noise", "true or false");
  p.sensor_noise = j.at("sensor_noise").get<bool>();
  return p;
}

// ---------------------------------------------------------------- the plate

GridDevice LoadGridDevice(const fs::path& file) {
  try {
    const json j = ReadJsonFile(file.string());
    const JsonNode root(j, file.string());
    // The kind first: another device's fixture is named as one, not by the
    // members a grid has not.
    const std::optional<JsonNode> kind = root.Find("kind");
    if (!kind) root.Fail("no \"kind\": not a grid device fixture (\"kind\": \"needle-grid\"); name a grid's id");
    if (kind->value() != "needle-grid")
      kind->Fail("expected \"needle-grid\", got " + DescribeValue(kind->value()) + ": not a grid device fixture");
    CheckMembers(root, {"id", "kind", "units", "description", "notes", "holes", "marker_board", "plate",
                          "tolerance_1sigma"});
    GridDevice d;
    d.id = root.At("id").NonEmptyString();
    const JsonNode holes = root.At("holes");
    CheckMembers(holes, {"rows", "cols", "pitch", "diameter", "origin"});
    d.layout.rows = holes.At("rows").IntIn(1, 100, "a number of rows");
    d.layout.cols = holes.At("cols").IntIn(1, 100, "a number of columns");
    d.layout.pitch_mm = holes.At("pitch").NumberIn(0.5, 500, "a hole pitch in mm");
    d.hole_diameter_mm = holes.At("diameter").NumberIn(0.1, 20, "a hole diameter in mm");
    const JsonNode origin = holes.At("origin");
    origin.ArraySize(3);
    for (std::size_t i = 0; i < 3; ++i) d.layout.origin[long(i)] = origin.At(i).NumberIn(-1e3, 1e3, "mm");
    const JsonNode board = root.At("marker_board");
    CheckMembers(board, {"inner_corners", "square_size", "margin"});
    CheckMembers(board.At("inner_corners"), {"cols", "rows"});
    d.board_cols = board.At("inner_corners").At("cols").IntIn(2, 100, "inner corners");
    d.board_rows = board.At("inner_corners").At("rows").IntIn(2, 100, "inner corners");
    d.square_mm = board.At("square_size").NumberIn(0.5, 200, "a square size in mm");
    if (const auto m = board.Find("margin")) d.margin_mm = m->NumberIn(0, 200, "a margin in mm");
    const JsonNode plate = root.At("plate");
    CheckMembers(plate, {"outline", "albedo", "hole_albedo"});
    plate.At("outline").ArraySize(4);
    for (std::size_t i = 0; i < 4; ++i) d.outline[i] = plate.At("outline").At(i).NumberIn(-1e3, 1e3, "mm");
    if (const auto v = plate.Find("albedo")) d.plate_albedo = v->NumberIn(0.02, 0.98, "an albedo");
    if (const auto v = plate.Find("hole_albedo")) d.hole_albedo = v->NumberIn(0.02, 0.98, "an albedo");
    if (const auto t = root.Find("tolerance_1sigma")) {
      CheckMembers(*t, {"hole_position"});
      if (const auto v = t->Find("hole_position")) d.hole_position_sigma_mm = v->NumberIn(0, 5, "mm");
    }
    return d;
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  }
}

// ---------------------------------------------------------------- protocol

Protocol MakeGridProtocol(const GridParams& p, const chain::GridLayout& layout, const std::string& axis,
                          double seat_position, double lift_position) {
  GridParamsFromJson(ToJson(p));  // the same checks as a file's
  std::vector<std::pair<int, int>> holes = p.holes;
  if (holes.empty()) {
    for (int r = 0; r < layout.rows; ++r)
      for (int c = 0; c < layout.cols; ++c) holes.push_back({r, c});
  }
  Protocol proto{"grid", ToJson(p), {}};
  proto.steps.push_back({.kind = StepKind::home, .device = axis});
  proto.steps.push_back({.kind = StepKind::move, .device = axis, .target = lift_position});
  proto.steps.push_back(
      {.kind = StepKind::acquire, .device = kGridFrameDevice, .axis = axis, .tags = {{"kind", "plate"}}});
  for (std::size_t i = 0; i < holes.size(); ++i) {
    const auto [r, c] = holes[i];
    if (r < 0 || r >= layout.rows || c < 0 || c >= layout.cols)
      throw std::invalid_argument("grid parameters: hole (" + std::to_string(r) + ", " + std::to_string(c) +
                                  ") is outside the " + std::to_string(layout.rows) + " x " +
                                  std::to_string(layout.cols) + " grid");
    const std::string name = "hole (" + std::to_string(r) + ", " + std::to_string(c) + ")";
    proto.steps.push_back({.kind = StepKind::checkpoint, .text = name});
    proto.steps.push_back({.kind = StepKind::move, .device = axis, .target = seat_position});
    proto.steps.push_back({.kind = StepKind::settle, .duration_s = p.dwell_s});
    proto.steps.push_back({.kind = StepKind::acquire, .device = kGridFrameDevice, .axis = axis,
                           .tags = {{"kind", "hole"}, {"index", i}, {"row", r}, {"col", c}}});
    proto.steps.push_back({.kind = StepKind::move, .device = axis, .target = lift_position});
  }
  return proto;
}

namespace {

// The ids of the needle-grid fixtures in a devices folder ("(none)").
std::string GridFixtureIds(const fs::path& folder) {
  std::vector<std::string> ids;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(folder, ec)) {
    if (e.path().extension() != ".json") continue;
    try {
      const json j = ReadJsonFile(e.path().string());
      if (j.is_object() && j.value("kind", "") == "needle-grid") ids.push_back(e.path().stem().string());
    } catch (const DocumentError&) {
      // Not a readable fixture: not one to offer.
    }
  }
  std::sort(ids.begin(), ids.end());
  std::string out;
  for (const std::string& id : ids) out += (out.empty() ? "" : ", ") + id;
  return out.empty() ? "(none)" : out;
}

struct GridRig {
  Bench bench;
  NeedleCameraBench camera;
  GridDevice device;
  RigidTransform T_camera_plate;  // truth
  std::string axis;
  double seat = 0, lift = 0;
  Eigen::Vector3d needle_direction = Eigen::Vector3d::UnitX();  // camera frame, tip to hub
  double corner_sigma_px = 0.05;
  double gross_error_mm = 5;
  GridParams params;
};

GridRig LoadGridRig(const ChainRunRequest& request) {
  GridRig rig;
  const json j = LoadNeedleBenchFile(request.bench_file, &rig.bench, &rig.camera);
  try {
    const JsonNode g = JsonNode(j, request.bench_file.string()).At(kGrid);
    CheckMembers(g, {"device", "T_camera_plate", "insertion_axis", "seat_position", "lift_position",
                       "needle_angle_deg", "needle_azimuth_deg", "corner_sigma_px", "gross_error_mm",
                       "acquisition"});
    const JsonNode device = g.At("device");
    const fs::path file = request.fixtures_root / "devices" / (device.NonEmptyString() + ".json");
    if (!fs::exists(file))
      device.Fail("no grid device fixture " + file.string() + "; name one of the needle-grid fixtures there: " +
                  GridFixtureIds(file.parent_path()));
    rig.device = LoadGridDevice(file);
    rig.T_camera_plate = ReadRotationVectorPose(g.At("T_camera_plate"));
    rig.axis = ReadBenchAxis(rig.bench, g.At("insertion_axis"), NeedleAxisKind::kLinear, false);
    rig.seat = g.At("seat_position").Number();
    rig.lift = g.At("lift_position").Number();
    const double angle = g.At("needle_angle_deg").NumberIn(5, 85, "an angle to the optical axis in deg") * kDeg;
    const double azimuth = g.At("needle_azimuth_deg").NumberIn(-360, 360, "an azimuth in deg") * kDeg;
    // The tip away from the camera: the hub comes towards it.
    rig.needle_direction = NeedleThrough(Eigen::Vector3d(0, 0, 1), std::numbers::pi - angle,
                                         std::numbers::pi + azimuth, 0)
                               .direction_camera;
    if (const auto v = g.Find("corner_sigma_px")) rig.corner_sigma_px = v->NumberIn(0, 5, "a corner noise in px");
    if (const auto v = g.Find("gross_error_mm")) rig.gross_error_mm = v->NumberIn(0.001, 1000, "a distance in mm");
    rig.params = GridParamsFromJson(MergeParameters(ToJson(GridParams{}), g.Find("acquisition"),
                                                    request.parameters, "grid"));
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  } catch (const std::invalid_argument& e) {
    throw BenchError(request.bench_file.string() + ": " + e.what());
  }
  if (!rig.params.sensor_noise) rig.camera.render.read_noise_sigma = 0, rig.camera.render.electrons_per_grey = 0;
  return rig;
}

// The base in view: its surface (holes as dark discs) at the holes' depth,
// and, for the plate frame, the marker plane on it (the checkerboard's
// print at z = 0 of the plate frame, the plane's body hiding the holes).
Scene PlateScene(const GridRig& rig, bool marker_plane) {
  const GridDevice& d = rig.device;
  Scene scene;
  ClutterPlane plate;
  plate.T_camera_plane = rig.T_camera_plate * RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, d.layout.origin.z()));
  plate.rect = {d.outline[0], d.outline[1], d.outline[2], d.outline[3]};
  plate.base_albedo = d.plate_albedo;
  for (int r = 0; r < d.layout.rows; ++r) {
    for (int c = 0; c < d.layout.cols; ++c) {
      ClutterShape hole;
      hole.kind = ClutterShape::Disc;
      hole.centre = d.layout.hole(r, c).head<2>();
      hole.half_size = Eigen::Vector2d::Constant(d.hole_diameter_mm / 2);
      hole.albedo = d.hole_albedo;
      plate.shapes.push_back(hole);
    }
  }
  scene.AddClutter(plate);
  if (marker_plane) scene.AddTarget(ChessboardPattern{d.board_cols, d.board_rows, d.square_mm, d.margin_mm}, rig.T_camera_plate);
  return scene;
}

std::vector<Eigen::Vector3d> BoardPoints(const GridDevice& d) {
  return TargetPoints(ChessboardSpec{d.board_cols, d.board_rows, d.square_mm});
}

std::optional<RigidTransform> PlatePose(const LensModel& lens, const GridDevice& d,
                                        const std::vector<Eigen::Vector2d>& corners) {
  std::vector<Eigen::Vector2d> normalized;
  for (const Eigen::Vector3d& v : lens.Unproject(corners)) normalized.push_back(v.head<2>() / v.z());
  return SolvePnPNormalized(BoardPoints(d), normalized);
}

double GreyAt(const ImageU8& image, const Eigen::Vector2d& q) {
  const int x = int(std::lround(q.x())), y = int(std::lround(q.y()));
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) return -1;
  return image.pixels[std::size_t(y) * std::size_t(image.width) + std::size_t(x)];
}

// The detector may start at either end of the board; the square touching
// its (-x, -y) corner is black (the print's convention), which fixes the
// labelling.
std::optional<std::vector<Eigen::Vector2d>> LabelledCorners(const ImageU8& image, const LensModel& lens,
                                                            const GridDevice& d, std::vector<Eigen::Vector2d> corners) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    const std::optional<RigidTransform> T = PlatePose(lens, d, corners);
    if (!T) return std::nullopt;
    const double s = d.square_mm;
    const double first = GreyAt(image, lens.Project(*T * Eigen::Vector3d(-s / 2, -s / 2, 0)));
    const double next = GreyAt(image, lens.Project(*T * Eigen::Vector3d(s / 2, -s / 2, 0)));
    if (first >= 0 && next >= 0 && first < next) return corners;
    std::reverse(corners.begin(), corners.end());
  }
  return std::nullopt;
}

std::string HoleName(int r, int c) { return "hole (" + std::to_string(r) + ", " + std::to_string(c) + ")"; }

// The located plate of the plate frame's record.
RigidTransform ReadPlate(const json& frame) {
  return RigidTransform::FromRotationVector(Vec3Of(frame.at("plate").at("rotation_vector")),
                                            Vec3Of(frame.at("plate").at("translation")));
}

chain::ChainLog LogFromFrames(const GridRig& rig, const json& frames) {
  chain::ChainLog log;
  log.source = "<live run>";
  log.protocol = chain::ChainProtocol::kGrid;
  log.frames = {{"camera", "camera"}, {"plate", "grid_plate"}};
  log.layout = rig.device.layout;
  log.conditions = {{"bench", rig.bench.name}, {"camera", rig.camera.camera}, {"tracker", "needle tracker (rigs/tracking)"}};
  std::string skipped;
  for (const json& f : frames) {
    if (f.at("kind") == "plate") {
      log.T_camera_plate = ReadPlate(f);
      continue;
    }
    if (!f.at("tracked").at("found").get<bool>()) {
      NoteSkipped(f, HoleName(f.at("row"), f.at("col")), &skipped);
      continue;
    }
    chain::GridSample s;
    s.index = int(log.grid.size());
    s.row = f.at("row");
    s.col = f.at("col");
    s.tip = Vec3Of(f.at("tracked").at("tip"));
    log.grid.push_back(s);
    log.time_s.push_back(f.at("time_s"));
  }
  if (!skipped.empty()) log.conditions["skipped"] = skipped;
  return log;
}

// The acquire steps' device: the plate frame (checkerboard -> plate pose),
// then per hole the twin's operator seats the tip, the frame is rendered and
// tracked.
class GridFrameDevice final : public NeedleFrameDevice {
 public:
  GridFrameDevice(GridRig& rig, const Protocol& protocol, const NeedleCameraTracker& tracker,
                  const ChainRunRequest& request)
      : NeedleFrameDevice(kGridFrameDevice, "grab a camera frame", protocol, rig.camera, tracker, request,
                          rig.bench.devices.clock),
        rig_(rig) {}

 private:
  Measured Record(uint64_t k, const json& tags, json* record) override {
    (*record)["kind"] = tags.at("kind");
    return tags.at("kind") == "plate" ? Plate(k, record) : Hole(k, tags, record);
  }

  chain::ChainLog ChainLogOf(const json& frames) const override { return LogFromFrames(rig_, frames); }

  Measured Plate(uint64_t k, json* record) {
    const NeedleBenchCamera::Shot shot = twin_.Render(PlateScene(rig_, true), std::nullopt, k);
    const std::string frame = "plate frame (step " + std::to_string(k) + ")";
    const GridDevice& d = rig_.device;
    const std::optional<BoardDetection> detection =
        DetectChessboard(shot.image, ChessboardSpec{d.board_cols, d.board_rows, d.square_mm}, {.quick_locator = true});
    const LensModel& lens = tracker_.calibration().lens;
    std::optional<std::vector<Eigen::Vector2d>> corners;
    if (detection) corners = LabelledCorners(shot.image, lens, d, detection->pixels);
    if (!corners)
      throw DeviceError(kGridFrameDevice, frame + ": the marker-plane checkerboard (" + std::to_string(d.board_cols) +
                                              " x " + std::to_string(d.board_rows) +
                                              " inner corners) is not found; the plate cannot be located");
    const RigidTransform T = *PlatePose(lens, d, *corners);
    json px = json::array();
    for (const Eigen::Vector2d& q : *corners) px.push_back({q.x(), q.y()});
    (*record)["corners_px"] = px;
    (*record)["plate"] = {{"rotation_vector", Vec3Json(T.rotation_vector())}, {"translation", Vec3Json(T.translation())}};
    return {double(corners->size()), "plate located: " + std::to_string(corners->size()) + " corners, " +
                                         "plate origin at " + std::to_string(T.translation().norm()) + " mm"};
  }

  Measured Hole(uint64_t k, const json& tags, json* record) {
    const int r = tags.at("row"), c = tags.at("col");
    const GridParams& p = rig_.params;
    // The operator's placement error in the plate plane, keyed to the step.
    const Eigen::Vector3d off(p.placement_sigma_mm * HashGaussian(p.placement_seed, 1, k),
                              p.placement_sigma_mm * HashGaussian(p.placement_seed, 2, k), 0);
    const Eigen::Vector3d hole = rig_.T_camera_plate * rig_.device.layout.hole(r, c);
    const Eigen::Vector3d tip = rig_.T_camera_plate * (rig_.device.layout.hole(r, c) + off);
    const NeedleBenchCamera::Shot shot =
        twin_.Render(PlateScene(rig_, false), rig_.camera.NeedleAt(tip, rig_.needle_direction), k);
    const std::string name = HoleName(r, c);
    track_needle::FrameResult tracked = tracker_.Track(name + " (step " + std::to_string(k) + ")", shot.image);
    RejectGrossError(r, c, &tracked);
    (*record)["row"] = r;
    (*record)["col"] = c;
    (*record)["tracked"] = TrackedJson(tracked);
    (*record)["truth"] = {{"tip", Vec3Json(tip)}, {"hole", Vec3Json(hole)}};
    const std::size_t total = (protocol_.steps.size() - 3) / 5;
    return {tracked.found ? 1.0 : 0.0, "sample " + std::to_string(tags.at("index").get<int>() + 1) + "/" +
                                           std::to_string(total) + ": " + name + ": " + DescribeTracked(tracked)};
  }

  // A tip farther from its hole (as the located plate puts it) than
  // gross_error_mm is a tracking failure (edges that are not the needle's
  // markings), not a measurement: skipped and named, never averaged in.
  void RejectGrossError(int r, int c, track_needle::FrameResult* tracked) const {
    if (!tracked->found) return;
    for (const json& f : frames_) {
      if (f.at("kind") != "plate") continue;
      const RigidTransform T = ReadPlate(f);
      const double d = (tracked->pose.tip_camera - T * rig_.device.layout.hole(r, c)).norm();
      if (d <= rig_.gross_error_mm) return;
      std::ostringstream m;
      m << "gross error: the tracked tip is " << d << " mm from the hole (more than gross_error_mm "
        << rig_.gross_error_mm << "): the edges found are not the needle's markings";
      tracked->found = false;
      tracked->reason = m.str();
    }
  }

  GridRig& rig_;
};

// ---------------------------------------------------------------- budget

chain::ErrorBudget GridBudget(const GridRig& rig, const NeedleCameraTracker& tracker, const json& frames,
                              double measured_rms) {
  const GridDevice& d = rig.device;
  const LensModel& lens = tracker.calibration().lens;
  std::vector<Eigen::Vector2d> corners;
  std::vector<const json*> holes;
  for (const json& f : frames) {
    if (f.at("kind") == "plate") {
      for (const json& q : f.at("corners_px")) corners.push_back({q.at(0).get<double>(), q.at(1).get<double>()});
    } else if (f.at("tracked").at("found").get<bool>()) {
      holes.push_back(&f);
    }
  }
  const auto flatten = [](const std::vector<Eigen::Vector2d>& q) {
    Eigen::VectorXd v(2 * long(q.size()));
    for (std::size_t i = 0; i < q.size(); ++i) v.segment<2>(2 * long(i)) = q[i];
    return v;
  };
  const auto unflatten = [](const Eigen::VectorXd& v) {
    std::vector<Eigen::Vector2d> q;
    for (long i = 0; i + 1 < v.size(); i += 2) q.push_back(v.segment<2>(i));
    return q;
  };
  const auto plate_point = [&](const LensModel& l, const std::vector<Eigen::Vector2d>& c, const Eigen::Vector3d& x) {
    const std::optional<RigidTransform> T = PlatePose(l, d, c);
    return T ? Eigen::Vector3d(*T * x) : Eigen::Vector3d::Constant(std::nan(""));
  };
  const auto tip_of = [&](const LensModel& l, const std::vector<Eigen::Vector2d>& q) {
    const auto t = tracker.TipFrom(l, q);
    return t ? t->tip : Eigen::Vector3d::Constant(std::nan(""));
  };
  const RigidTransform T_plate = *PlatePose(lens, d, corners);

  std::vector<Eigen::MatrixXd> intrinsics, edges, board, placement, print;
  const double se = tracker.settings().edge_sigma_px, sc = rig.corner_sigma_px;
  const Eigen::Matrix<double, 3, 2> in_plane = T_plate.rotation().leftCols<2>();
  for (const json* f : holes) {
    const std::vector<Eigen::Vector2d> q = EdgePointsOf(*f);
    const Eigen::Vector3d hole = d.layout.hole(f->at("row"), f->at("col"));
    if (const auto& cov = tracker.intrinsics_covariance()) {
      const Eigen::VectorXd theta = Eigen::Map<const Eigen::VectorXd>(lens.intrinsics().data(), long(lens.intrinsics().size()));
      intrinsics.push_back(chain::PropagateSource(
          [&](const Eigen::VectorXd& t) -> Eigen::VectorXd {
            const LensModel l(lens.name(), std::vector<double>(t.data(), t.data() + t.size()), lens.imager());
            return tip_of(l, q) - plate_point(l, corners, hole);
          },
          theta, *cov));
    }
    if (se > 0) {
      const long n = 2 * long(q.size());
      edges.push_back(chain::PropagateSource(
          [&](const Eigen::VectorXd& v) -> Eigen::VectorXd { return tip_of(lens, unflatten(v)); }, flatten(q),
          Eigen::MatrixXd::Identity(n, n) * se * se));
    }
    if (sc > 0) {
      const long n = 2 * long(corners.size());
      board.push_back(chain::PropagateSource(
          [&](const Eigen::VectorXd& v) -> Eigen::VectorXd { return -plate_point(lens, unflatten(v), hole); },
          flatten(corners), Eigen::MatrixXd::Identity(n, n) * sc * sc));
    }
    placement.push_back(in_plane * in_plane.transpose() * rig.params.placement_sigma_mm * rig.params.placement_sigma_mm);
    print.push_back(in_plane * in_plane.transpose() * d.hole_position_sigma_mm * d.hole_position_sigma_mm);
  }
  std::vector<chain::BudgetTerm> terms;
  if (tracker.intrinsics_covariance()) terms.push_back(chain::MakeBudgetTerm("camera intrinsics", true, intrinsics));
  terms.push_back(chain::MakeBudgetTerm("edge-point noise", false, edges));
  terms.push_back(chain::MakeBudgetTerm("checkerboard pose noise", true, board));
  terms.push_back(chain::MakeBudgetTerm("placement error", false, placement));
  if (d.hole_position_sigma_mm > 0) terms.push_back(chain::MakeBudgetTerm("hole print tolerance", false, print));
  return chain::MakeErrorBudget("needle tip (tracker) vs grid hole (checkerboard pose), camera frame",
                                std::move(terms), measured_rms);
}

json GridTruth(const GridRig& rig, const json& frames) {
  json samples = json::array();
  double ss = 0, ss_tracker = 0;
  int n = 0;
  for (const json& f : frames) {
    if (f.at("kind") != "hole" || !f.at("tracked").at("found").get<bool>()) continue;
    const Eigen::Vector3d tip = Vec3Of(f.at("tracked").at("tip"));
    const Eigen::Vector3d true_hole = Vec3Of(f.at("truth").at("hole"));
    const Eigen::Vector3d true_tip = Vec3Of(f.at("truth").at("tip"));
    samples.push_back({{"sample", n},
                       {"row", f.at("row")},
                       {"col", f.at("col")},
                       {"true_tip", Vec3Json(true_tip)},
                       {"true_hole", Vec3Json(true_hole)},
                       {"error_mm", Vec3Json(tip - true_hole)},
                       {"tracker_error_mm", Vec3Json(tip - true_tip)}});
    ss += (tip - true_hole).squaredNorm();
    ss_tracker += (tip - true_tip).squaredNorm();
    ++n;
  }
  return {{"T_camera_plate",
           {{"rotation_vector", Vec3Json(rig.T_camera_plate.rotation_vector())},
            {"translation", Vec3Json(rig.T_camera_plate.translation())}}},
          {"samples", samples},
          // The test's figure with the true holes: what the evaluation,
          // which has only the checkerboard's pose, estimates.
          {"error_rms_mm", n ? std::sqrt(ss / n) : 0.0},
          {"tracker_rms_mm", n ? std::sqrt(ss_tracker / n) : 0.0}};
}

}  // namespace

ChainRunResult RunGridProtocol(const ChainRunRequest& request) {
  GridRig rig = LoadGridRig(request);
  const NeedleCameraTracker tracker(request.calibrations, rig.camera.tracker);
  Protocol protocol;
  try {
    protocol = MakeGridProtocol(rig.params, rig.device.layout, rig.axis, rig.seat, rig.lift);
  } catch (const std::invalid_argument& e) {
    throw ProtocolError(e.what());
  }
  auto device = std::make_shared<GridFrameDevice>(rig, protocol, tracker, request);
  ChainRunResult result;
  result.run = RunNeedleProtocol(request, rig.bench, protocol, device);
  result.chain_log_file = NeedleChainLogFile(request.run_dir);
  const json frames = ReadNeedleFrames(request.run_dir);
  bool have_plate = false;
  for (const json& f : frames) have_plate = have_plate || f.at("kind") == "plate";
  if (!have_plate) return result;
  result.log = WriteNeedleRunFiles(request.run_dir, LogFromFrames(rig, frames), frames, "<live run>");
  result.truth = GridTruth(rig, frames);
  if (result.log.grid.size() < 3) return result;
  try {
    const chain::ChainEvaluation evaluation = chain::EvaluateChainLog(result.log);
    result.budget = GridBudget(rig, tracker, frames, evaluation.grid->error.rms);
  } catch (const chain::ChainInputError&) {
    // No figures to budget: the evaluation of the log names the reason.
  }
  return result;
}

}  // namespace calbench::rigs
