#include "rigs/protocol/wedge_protocol.h"

#include <bit>
#include <cstdio>
#include <sstream>
#include <stdexcept>

#include "libcal/camera/opencv_api.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"
#include "libcal/io/json_geometry.h"

namespace calbench::rigs {

namespace fs = std::filesystem;
using nlohmann::json;

json ToJson(const WedgeParams& p) {
  return {{"positions", p.positions}, {"step_mm", p.step_mm}, {"first", p.first},
          {"speed", p.speed},         {"dwell_s", p.dwell_s}};
}

WedgeParams WedgeParamsFromJson(const json& j) {
  const auto bad = [&](const char* key, const char* expected) {
    throw std::invalid_argument(std::string("wedge acquisition parameters: \"") + key + "\" " +
                                (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") +
                                " (expected " + expected + ")");
  };
  if (!j.is_object()) throw std::invalid_argument("wedge acquisition parameters: expected an object");
  WedgeParams p;
  if (!j.contains("positions") || !j.at("positions").is_number_integer() || j.at("positions") < 1 ||
      j.at("positions") > 10000)
    bad("positions", "an integer in [1, 10000]");
  p.positions = j.at("positions").get<int>();
  const auto number = [&](const char* key, bool nonnegative) {
    if (!j.contains(key) || !j.at(key).is_number() || (nonnegative && j.at(key).get<double>() < 0))
      bad(key, nonnegative ? "a number >= 0" : "a number");
    return j.at(key).get<double>();
  };
  p.step_mm = number("step_mm", false);
  p.first = number("first", false);
  p.speed = number("speed", true);
  p.dwell_s = number("dwell_s", true);
  if (p.positions > 1 && p.step_mm == 0) bad("step_mm", "a non-zero step for more than one position");
  return p;
}

json TransformToJson(const RigidTransform& T) {
  const Eigen::Matrix4d M = T.matrix();
  json rows = json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return rows;
}

RigidTransform TransformFromJson(const json& j) {
  Eigen::Matrix4d M;
  const auto bad = [&] { throw std::invalid_argument("expected a rigid 4x4 row-major matrix, got " + DescribeValue(j)); };
  if (!j.is_array() || j.size() != 4) bad();
  for (int r = 0; r < 4; ++r) {
    if (!j[r].is_array() || j[r].size() != 4) bad();
    for (int c = 0; c < 4; ++c) {
      if (!j[r][c].is_number()) bad();
      M(r, c) = j[r][c].get<double>();
    }
  }
  const Eigen::Matrix3d R = M.topLeftCorner<3, 3>();
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
      M.row(3) != Eigen::RowVector4d(0, 0, 0, 1) || R.determinant() < 0)
    bad();
  return RigidTransform::FromMatrix(M);
}

// ---------------------------------------------------------------- the scene

namespace {

struct Scene {
  RigidTransform T_phantom_transducer, T_tracker_phantom;
};

// The scene with the carriage at true position x: the stage translates the
// carried part by (x - reference) along the axis direction (phantom frame).
Scene SceneAt(const WedgeGeometry& r, double x) {
  const RigidTransform shift(Eigen::Matrix3d::Identity(), (x - r.reference_position) * r.axis_direction);
  if (r.stage_carries_probe)
    return {shift * r.T_phantom_transducer_reference, r.T_tracker_phantom_reference};
  const RigidTransform T_tracker_transducer = r.T_tracker_phantom_reference * r.T_phantom_transducer_reference;
  const RigidTransform T_phantom_transducer = shift.inverse() * r.T_phantom_transducer_reference;
  return {T_phantom_transducer, T_tracker_transducer * T_phantom_transducer.inverse()};
}

}  // namespace

double WedgeRig::TrueStagePosition() const { return bench.carriages.at(stage)->position(); }
RigidTransform WedgeRig::TruePhantomTransducer() const {
  return SceneAt(geometry, TrueStagePosition()).T_phantom_transducer;
}
RigidTransform WedgeRig::TrueTrackerPhantom() const {
  return SceneAt(geometry, TrueStagePosition()).T_tracker_phantom;
}
RigidTransform WedgeRig::TrueTrackerTransducer() const {
  const Scene s = SceneAt(geometry, TrueStagePosition());
  return s.T_tracker_phantom * s.T_phantom_transducer;
}

// ---------------------------------------------------------------- bench file

namespace {

// A sim-only device section: the only backend there is a twin for.
void RequireSim(const JsonNode& n, const char* what) {
  if (const auto b = n.Find("backend"); b && b->String() != "sim")
    b->Fail(std::string("backend \"") + b->String() + "\" is not available for the " + what +
            " (sim; a real driver implements rigs/tracking/tracker.h)");
}

}  // namespace

std::shared_ptr<BModeTwin> ReadBModeTwinSection(const JsonNode& section) {
  const JsonNode probe = section.At("probe");
  CheckMembers(probe, {"backend", "depth_mm", "scan_lines", "T_transducer_array"});
  RequireSim(probe, "probe");
  LinearProbe lp;
  if (const auto v = probe.Find("depth_mm")) lp.depth_mm = v->PositiveNumber();
  if (const auto v = probe.Find("scan_lines")) lp.scan_lines = v->IntIn(2, 4096, "a number of scan lines");
  lp.T_transducer_array = ReadRotationVectorPose(probe.At("T_transducer_array"));
  ScannerSettings ss;
  if (const auto scanner = section.Find("scanner")) {
    CheckMembers(*scanner, {"width", "height", "assumed_speed_of_sound"});
    if (const auto v = scanner->Find("width")) ss.width = v->IntIn(8, 8192, "an image width (px)");
    if (const auto v = scanner->Find("height")) ss.height = v->IntIn(8, 8192, "an image height (px)");
    if (const auto v = scanner->Find("assumed_speed_of_sound"))
      ss.assumed_speed_of_sound = v->NumberIn(1000, 2000, "a speed of sound (m/s)");
  }
  Medium m;
  if (const auto medium = section.Find("medium")) {
    CheckMembers(*medium, {"speed_of_sound", "seed", "scatterer_density_per_mm3"});
    if (const auto v = medium->Find("speed_of_sound")) m.speed_of_sound = v->NumberIn(1000, 2000, "a speed of sound (m/s)");
    if (const auto v = medium->Find("seed")) m.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
    if (const auto v = medium->Find("scatterer_density_per_mm3"))
      m.scatterer_density_per_mm3 = v->NumberIn(0, 2000, "a scatterer density per mm^3");
  }
  try {
    return std::make_shared<BModeTwin>(lp, ss, m);
  } catch (const std::invalid_argument& e) {
    probe.Fail(e.what());
  }
}

namespace {

SimTrackerConfig ReadTrackerConfig(const JsonNode& n) {
  SimTrackerConfig c;
  CheckMembers(n, {"name", "backend", "probe_body", "phantom_body", "noise_mm", "noise_deg", "seed", "sim"});
  if (const auto v = n.Find("noise_mm")) c.noise_mm = v->NonNegativeNumber();
  if (const auto v = n.Find("noise_deg")) c.noise_deg = v->NonNegativeNumber();
  if (const auto v = n.Find("seed")) c.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto sim = n.Find("sim")) {
    CheckMembers(*sim, {"hidden_bodies", "stop_answering_after", "absent"});
    if (const auto h = sim->Find("hidden_bodies"))
      for (std::size_t i = 0; i < h->ArraySize(); ++i) c.hidden_bodies.push_back(h->At(i).NonEmptyString());
    if (const auto v = sim->Find("stop_answering_after"))
      c.stop_answering_after = v->IntIn(0, 1 << 30, "a count of answers (0 = never)");
    if (const auto v = sim->Find("absent")) c.absent = v->Bool();
  }
  return c;
}

// Without "first", the positions are centred on the reference position
// (the probe's design placement over the phantom).
WedgeParams ReadAcquisition(const std::optional<JsonNode>& n, double reference_position) {
  json j = ToJson(WedgeParams{});
  if (n) {
    n->RequireObject();
    for (const auto& [key, value] : n->value().items()) {
      if (!j.contains(key)) n->At(key).Fail("unknown acquisition parameter (positions, step_mm, first, speed, dwell_s)");
      j[key] = value;
    }
  }
  WedgeParams p;
  try {
    p = WedgeParamsFromJson(j);
  } catch (const std::invalid_argument& e) {
    n->Fail(e.what());
  }
  if (!n || !n->Find("first")) p.first = reference_position - (p.positions - 1) * p.step_mm / 2;
  return p;
}

void ReadWedgeSection(WedgeRig& rig, const JsonNode& w, const fs::path& fixtures_root) {
  CheckMembers(w, {"stage", "carries", "reference_position", "axis_direction", "phantom", "T_tracker_phantom", "probe",
                   "scanner", "medium", "acquisition", "tracker"});
  const JsonNode stage = w.At("stage");
  rig.stage = stage.NonEmptyString();
  if (!rig.bench.devices.axes.count(rig.stage) ||
      !dynamic_cast<const LinearAxis*>(rig.bench.devices.axes.at(rig.stage).get()))
    stage.Fail("\"" + rig.stage + "\" is not a linear_axis of this bench's devices");
  if (!rig.bench.carriages.count(rig.stage))
    stage.Fail("\"" + rig.stage + "\" is not simulated: the wedge acquisition needs the B-mode twin, "
               "which a real stage cannot move");
  const JsonNode carries = w.At("carries");
  if (carries.String() != "probe" && carries.String() != "phantom") carries.FailExpected("\"probe\" or \"phantom\"");
  rig.geometry.stage_carries_probe = carries.String() == "probe";
  rig.geometry.reference_position = w.At("reference_position").Number();
  const JsonNode dir = w.At("axis_direction");
  dir.ArraySize(3);
  for (std::size_t i = 0; i < 3; ++i) rig.geometry.axis_direction[long(i)] = dir.At(i).Number();
  if (!(rig.geometry.axis_direction.norm() > 1e-9)) dir.FailExpected("a non-zero direction");
  rig.geometry.axis_direction.normalize();

  const JsonNode phantom = w.At("phantom");
  rig.phantom =
      ReadBenchFixture(phantom, fixtures_root, "phantoms", "phantom", [](const fs::path& f) { return LoadPhantom(f); });
  if (!rig.phantom.T_phantom_array_nominal)
    phantom.Fail("phantom \"" + rig.phantom.id + "\" has no T_phantom_array_nominal (the probe placement it is designed for)");
  rig.geometry.T_tracker_phantom_reference = ReadRotationVectorPose(w.At("T_tracker_phantom"));

  rig.twin = ReadBModeTwinSection(w);
  const LinearProbe& lp = rig.twin->probe();
  rig.geometry.T_phantom_transducer_reference = *rig.phantom.T_phantom_array_nominal * lp.T_transducer_array.inverse();

  rig.acquisition = ReadAcquisition(w.Find("acquisition"), rig.geometry.reference_position);

  const JsonNode tracker = w.At("tracker");
  RequireSim(tracker, "tracker");
  const std::string name = tracker.At("name").NonEmptyString();
  rig.probe_body = tracker.At("probe_body").NonEmptyString();
  rig.phantom_body = tracker.At("phantom_body").NonEmptyString();
  rig.tracker = std::make_shared<SimTracker>(name, ReadTrackerConfig(tracker), rig.bench.devices.clock);
  try {
    rig.tracker->configure();
  } catch (const DeviceError& e) {
    tracker.Fail(std::string("device not available: ") + e.what());
  }
}

}  // namespace

WedgeRig LoadWedgeRigJson(const json& j, const std::string& source, const fs::path& fixtures_root) {
  WedgeRig rig;
  rig.bench = LoadBenchJson(j, source);
  ReadBenchSection(j, source, "wedge", [&](const JsonNode& w) { ReadWedgeSection(rig, w, fixtures_root); });
  // The tracker reads the true scene of this rig's stage: copies of the
  // geometry, so the rig may be moved.
  const std::shared_ptr<SimCarriage> carriage = rig.bench.carriages.at(rig.stage);
  const auto scene = [carriage, g = rig.geometry] { return SceneAt(g, carriage->position()); };
  rig.tracker->add_body(rig.probe_body, [scene] {
    const Scene s = scene();
    return s.T_tracker_phantom * s.T_phantom_transducer;
  });
  const RigidTransform T_phantom_target = rig.phantom.target.T_phantom_target;
  rig.tracker->add_body(rig.phantom_body, [scene, T_phantom_target] {
    return scene().T_tracker_phantom * T_phantom_target;
  });
  return rig;
}

WedgeRig LoadWedgeRig(const fs::path& bench_file, const fs::path& fixtures_root) {
  return LoadBenchRig(bench_file, [&](const json& j, const std::string& source) {
    return LoadWedgeRigJson(j, source, fixtures_root);
  });
}

// ---------------------------------------------------------------- protocol

Protocol MakeWedgeProtocol(const WedgeParams& p, const std::string& stage, const Axis& axis) {
  Protocol proto{"wedge-acquisition", ToJson(p), {}};
  const AxisLimits& l = axis.limits();
  proto.steps.push_back({.kind = StepKind::home, .device = stage});
  for (int i = 0; i < p.positions; ++i) {
    const double x = p.first + i * p.step_mm;
    if (!(x >= l.soft_min && x <= l.soft_max)) {
      std::ostringstream m;
      m << "wedge acquisition: position " << i << " at " << x << " mm is outside the soft limits ["
        << l.soft_min << ", " << l.soft_max << "] mm of " << stage << " (first " << p.first << ", step "
        << p.step_mm << ", " << p.positions << " positions)";
      throw std::invalid_argument(m.str());
    }
    proto.steps.push_back({.kind = StepKind::move, .device = stage, .target = x, .speed = p.speed});
    proto.steps.push_back({.kind = StepKind::settle, .duration_s = p.dwell_s});
    proto.steps.push_back({.kind = StepKind::acquire, .device = kWedgeFrameDevice, .axis = stage,
                           .tags = {{"index", i}, {"nominal", x}}});
    proto.steps.push_back({.kind = StepKind::checkpoint, .text = "frame " + std::to_string(i)});
  }
  return proto;
}

fs::path WedgeRunLog(const fs::path& run_dir) { return RunLogIn(run_dir); }

namespace {

std::string FrameStem(int index) {
  char b[32];
  std::snprintf(b, sizeof b, "frame-%03d", index);
  return b;
}

void WriteJson(const fs::path& path, const json& j, bool replace = false) {
  const WriteResult r = WriteFileAtomically(path, FormatJson(j) + "\n", {.force = replace});
  // A derived file (the manifest) is rebuilt from the log: no backup kept.
  if (r.backup) fs::remove(*r.backup);
}

// MetaImage with inline data: DimSize samples x lines, so sample s of line
// l is element l * samples + s, as in RfLines.
std::string MetaImage(const RfLines& rf) {
  static_assert(std::endian::native == std::endian::little, "MetaImage writer assumes little endian");
  std::ostringstream h;
  h << "ObjectType = Image\nNDims = 2\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
    << "ElementSpacing = 1 1\nDimSize = " << rf.num_samples << " " << rf.num_lines
    << "\nElementType = MET_FLOAT\nElementDataFile = LOCAL\n";
  std::string out = h.str();
  out.append(reinterpret_cast<const char*>(rf.rf.data()), rf.rf.size() * sizeof(float));
  return out;
}

json PoseRecord(const std::string& body, const TrackedPose& p) {
  return {{"body", body}, {"T_tracker_body", TransformToJson(p.T_tracker_body)}, {"t_s", p.t_s}};
}

// The acquire steps' device: one frame and its poses per call, written to
// the run folder before the runner logs the sample. What it "measures" is
// the stage position as the tracker sees it (the carried part's
// displacement along the axis from the reference position), a check of the
// stage independent of its step count.
class WedgeFrameDevice final : public PositionReference {
 public:
  WedgeFrameDevice(WedgeRig& rig, const Protocol& protocol, fs::path run_dir)
      : PositionReference(kWedgeFrameDevice), rig_(rig), protocol_(protocol), run_dir_(std::move(run_dir)) {}

  double measure(uint64_t k) override {
    require_active("acquire a frame");
    const int index = protocol_.steps.at(k).tags.at("index").get<int>();
    const std::string stem = FrameStem(index);
    const fs::path frames = run_dir_ / "frames", truth = run_dir_ / "truth";
    // Files of this frame from a process that died before logging it are
    // incomplete by definition: acquired again, identically (keyed to k).
    for (const fs::path& f : {frames / (stem + ".json"), frames / (stem + ".png"),
                              frames / (stem + ".rf.mha"), truth / (stem + ".json")})
      fs::remove(f);

    Tracker& tracker = *rig_.tracker;
    const TrackedPose probe = tracker.pose(rig_.probe_body, k);
    const TrackedPose target = tracker.pose(rig_.phantom_body, k);
    const BModeFrame frame = rig_.twin->Render(rig_.phantom, rig_.TruePhantomTransducer(), k);

    const fs::path partial = frames / ("." + stem + ".partial.png");
    WriteImage(partial.string(), frame.image);
    fs::rename(partial, frames / (stem + ".png"));
    WriteFileAtomically(frames / (stem + ".rf.mha"), MetaImage(frame.lines));
    WriteJson(truth / (stem + ".json"), TruthRecord(index, frame));

    const ImagingTruth& t = rig_.twin->truth();
    const double commanded = rig_.bench.devices.axis(rig_.stage).position();
    const double measured = TrackedStagePosition(probe.T_tracker_body, target.T_tracker_body);
    WriteJson(frames / (stem + ".json"),
              {{"index", index},
               {"step", k},
               {"image", stem + ".png"},
               {"rf", stem + ".rf.mha"},
               {"image_size", {frame.image.width, frame.image.height}},
               {"rf_size", {{"lines", frame.lines.num_lines}, {"samples", frame.lines.num_samples}}},
               {"rf_sampling_frequency_mhz", frame.lines.sampling_frequency_mhz},
               {"nominal_pixel_spacing_mm", {t.nominal_pixel_spacing_mm.x(), t.nominal_pixel_spacing_mm.y()}},
               {"assumed_speed_of_sound", rig_.twin->scanner().assumed_speed_of_sound},
               {"stage", {{"axis", rig_.stage}, {"commanded", commanded}, {"tracked", measured},
                          {"carries", rig_.geometry.stage_carries_probe ? "probe" : "phantom"}}},
               {"tracker", {{"device", tracker.name()}, {"probe", PoseRecord(rig_.probe_body, probe)},
                            {"phantom_target", PoseRecord(rig_.phantom_body, target)}}},
               {"phantom", rig_.phantom.id}});
    return measured;
  }

 protected:
  // The tracker is not a step's device: it comes up and goes down with the
  // frame device, so a failed run leaves it inactive like the stage.
  void on_activate() override {
    if (rig_.tracker->lifecycle() == Lifecycle::unconfigured) rig_.tracker->configure();
    if (rig_.tracker->lifecycle() == Lifecycle::inactive) rig_.tracker->activate();
  }
  void on_deactivate() override {
    if (rig_.tracker->lifecycle() == Lifecycle::active) rig_.tracker->deactivate();
  }

 private:
  double TrackedStagePosition(const RigidTransform& T_tracker_probe, const RigidTransform& T_tracker_target) const {
    const WedgeGeometry& g = rig_.geometry;
    const RigidTransform T_phantom_transducer =
        rig_.phantom.target.T_phantom_target * T_tracker_target.inverse() * T_tracker_probe;
    const double shift = g.axis_direction.dot(T_phantom_transducer.translation() -
                                              g.T_phantom_transducer_reference.translation());
    return g.reference_position + (g.stage_carries_probe ? shift : -shift);
  }

  json TruthRecord(int index, const BModeFrame& frame) const {
    json faces = json::array();
    for (const FaceLineTruth& f : frame.faces)
      faces.push_back({{"name", f.name}, {"visible", f.visible}, {"v_at_u0", f.v_at_u0},
                       {"slope", f.slope}, {"u_range", {f.u_min, f.u_max}}});
    return {{"GROUND_TRUTH", "simulation truth for tests; never an input of a calibration"},
            {"index", index},
            {"stage_true_position", rig_.TrueStagePosition()},
            {"T_tracker_probe", TransformToJson(rig_.TrueTrackerTransducer())},
            {"T_tracker_phantom_target",
             TransformToJson(rig_.TrueTrackerPhantom() * rig_.phantom.target.T_phantom_target)},
            {"T_phantom_transducer", TransformToJson(rig_.TruePhantomTransducer())},
            {"face_lines", faces}};
  }

  WedgeRig& rig_;
  const Protocol& protocol_;
  fs::path run_dir_;
};

void WriteImagingTruth(const WedgeRig& rig, const fs::path& run_dir) {
  const fs::path path = run_dir / "truth" / "imaging.json";
  if (fs::exists(path)) return;
  const ImagingTruth& t = rig.twin->truth();
  WriteJson(path, {{"GROUND_TRUTH", "simulation truth for tests; never an input of a calibration"},
                   {"T_transducer_image", TransformToJson(t.T_transducer_image)},
                   {"pixel_spacing_mm", {t.pixel_spacing_mm.x(), t.pixel_spacing_mm.y()}},
                   {"nominal_pixel_spacing_mm", {t.nominal_pixel_spacing_mm.x(), t.nominal_pixel_spacing_mm.y()}},
                   {"depth_scale", t.depth_scale},
                   {"speed_of_sound", rig.twin->medium().speed_of_sound},
                   {"T_transducer_array", TransformToJson(rig.twin->probe().T_transducer_array)},
                   {"T_tracker_phantom_reference", TransformToJson(rig.geometry.T_tracker_phantom_reference)},
                   {"T_phantom_transducer_reference", TransformToJson(rig.geometry.T_phantom_transducer_reference)},
                   {"reference_position", rig.geometry.reference_position},
                   {"axis_direction_phantom", {rig.geometry.axis_direction.x(), rig.geometry.axis_direction.y(),
                                               rig.geometry.axis_direction.z()}},
                   {"T_phantom_target", TransformToJson(rig.phantom.target.T_phantom_target)}});
}

RunResult Run(WedgeRig& rig, const WedgeParams& params, const fs::path& run_dir, const RunInfo& info,
              RunControl& control, bool resume) {
  const Protocol protocol = MakeWedgeProtocol(params, rig.stage, rig.bench.devices.axis(rig.stage));
  CheckRunFolder(run_dir, resume);
  fs::create_directories(run_dir / "frames");
  fs::create_directories(run_dir / "truth");
  WriteImagingTruth(rig, run_dir);  // first: a run killed at once still has its truth
  const RunResult r = RunWithDevice(resume, protocol, rig.bench.devices, info, run_dir, control,
                                    std::make_shared<WedgeFrameDevice>(rig, protocol, run_dir));
  WriteWedgeManifest(run_dir);
  return r;
}

}  // namespace

RunResult StartWedgeRun(WedgeRig& rig, const WedgeParams& params, const fs::path& run_dir,
                        const RunInfo& info, RunControl& control) {
  return Run(rig, params, run_dir, info, control, /*resume=*/false);
}

RunResult ResumeWedgeRun(WedgeRig& rig, const WedgeParams& params, const fs::path& run_dir,
                         const RunInfo& info, RunControl& control) {
  return Run(rig, params, run_dir, info, control, /*resume=*/true);
}

WedgeParams WedgeParamsFromRun(const fs::path& run_dir) {
  return ParseProtocolParameters(WedgeRunLog(run_dir), "wedge-acquisition", "a wedge acquisition", WedgeParamsFromJson);
}

json WriteWedgeManifest(const fs::path& run_dir) {
  const fs::path log = WedgeRunLog(run_dir);
  const RunLogContents c = ReadRunLog(log);
  json frames = json::array();
  std::string status = "running", message;
  for (size_t i = 0; i < c.records.size(); ++i) {
    const json& r = c.records[i];
    if (r.at("type") == "stop") {
      status = r.at("status").get<std::string>();
      message = r.at("message").get<std::string>();
    }
    if (r.at("type") == "resume") status = "running";
    if (r.at("type") != "sample" || r.at("device") != kWedgeFrameDevice) continue;
    if (!r.at("tags").contains("index") || !r.at("tags").at("index").is_number_integer())
      throw RunLogError(RunLogPlace(log, c.lines[i]) + ": wedge frame sample without an integer tags/index");
    const fs::path record = run_dir / "frames" / (FrameStem(r.at("tags").at("index").get<int>()) + ".json");
    try {
      frames.push_back(ReadJsonFile(record.string()));
    } catch (const DocumentError& e) {
      throw RunLogError(RunLogPlace(log, c.lines[i]) + ": the frame it records is unreadable: " + e.what());
    }
  }
  const json manifest = {{"kind", "wedge-acquisition-manifest"},
                         {"run_log", "run.jsonl"},
                         {"parameters", ToJson(WedgeParamsFromRun(run_dir))},
                         {"status", status},
                         {"message", message},
                         {"truth", "truth/ (ground truth of the simulation, for tests only)"},
                         {"frames", frames}};
  WriteJson(run_dir / "manifest.json", manifest, /*replace=*/true);
  return manifest;
}

}  // namespace calbench::rigs
