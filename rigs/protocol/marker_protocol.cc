#include "rigs/protocol/marker_protocol.h"

#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <sstream>
#include <stdexcept>

#include "libcal/io/json_geometry.h"
#include "libcal/io/document_error.h"
#include "libcal/io/provenance.h"
#include "libcal/marker/volume_recording.h"
#include "rigs/marker/volume_ridge_source.h"

namespace calbench::rigs {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kDeg = kPi / 180;
constexpr const char* kCalibrationSet = "calibration";
constexpr const char* kValidationSet = "validation";

}  // namespace

// ---------------------------------------------------------------- parameters

json ToJson(const MarkerParams& p) {
  return {{"turns", p.turns},
          {"frames_per_turn", p.frames_per_turn},
          {"validation_turns", p.validation_turns},
          {"validation_locations", p.validation_locations},
          {"validation_seed", p.validation_seed},
          {"start_angle", p.start_angle},
          {"speed", p.speed},
          {"keep_volumes", p.keep_volumes}};
}

MarkerParams MarkerParamsFromJson(const json& j) {
  const auto bad = [&](const char* key, const char* expected) {
    throw std::invalid_argument(std::string("marker acquisition parameters: \"") + key + "\" " +
                                (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") + " (expected " +
                                expected + ")");
  };
  if (!j.is_object()) throw std::invalid_argument("marker acquisition parameters: expected an object");
  const auto number = [&](const char* key, double lo, double hi, const char* expected) {
    if (!j.contains(key) || !j.at(key).is_number() || !(j.at(key).get<double>() >= lo) ||
        !(j.at(key).get<double>() <= hi))
      bad(key, expected);
    return j.at(key).get<double>();
  };
  const auto integer = [&](const char* key, long long lo, long long hi, const char* expected) {
    if (!j.contains(key) || !j.at(key).is_number_integer() || j.at(key).get<long long>() < lo ||
        j.at(key).get<long long>() > hi)
      bad(key, expected);
    return j.at(key).get<long long>();
  };
  MarkerParams p;
  p.turns = number("turns", 2, 100, "at least 2 full turns (the calibration's folds are whole turns), <= 100");
  p.frames_per_turn = static_cast<int>(integer("frames_per_turn", 24, 3600, "an integer in [24, 3600]"));
  p.validation_turns = number("validation_turns", 1, 100, "a number of turns in [1, 100]");
  p.validation_locations = static_cast<int>(integer("validation_locations", 0, 1000, "an integer in [0, 1000]"));
  p.validation_seed = static_cast<uint64_t>(integer("validation_seed", 0, 1LL << 40, "a seed >= 0"));
  p.start_angle = number("start_angle", -1e3, 1e3, "a roll axis position in rad");
  p.speed = number("speed", 0, 1e3, "a roll speed >= 0 in rad/s");
  if (j.contains("keep_volumes")) {  // optional: run logs from before it have none
    if (!j.at("keep_volumes").is_boolean()) bad("keep_volumes", "true or false");
    p.keep_volumes = j.at("keep_volumes").get<bool>();
  }
  return p;
}

std::vector<MarkerLocation> HeldOutMarkerLocations(const MarkerParams& params) {
  std::mt19937_64 rng(params.validation_seed);
  std::uniform_real_distribution<double> x(-15, 15), z(35, 65), phi(30 * kDeg, 60 * kDeg);
  std::vector<MarkerLocation> out;
  for (int k = 0; k < params.validation_locations; ++k) {
    const double xk = x(rng), zk = z(rng), pk = phi(rng);
    out.push_back({xk, zk, pk});
  }
  return out;
}

// ---------------------------------------------------------------- the rig

MarkerLocation MarkerRig::TrueLocation(double* t) const {
  const auto& robot_twin = dynamic_cast<const SimRobot&>(*bench.devices.robots.at(robot));
  double along = 0;
  const MarkerLocation where = placement.LocationOf(robot_twin.true_T_base_wrist(), &along);
  if (t) *t = along + marker_offset_mm;
  return where;
}

double MarkerRig::TrueRoll() const { return bench.carriages.at(roll_axis)->position(); }

namespace {

MarkerParams ReadAcquisition(const std::optional<JsonNode>& n) {
  json j = ToJson(MarkerParams{});
  if (!n) return MarkerParamsFromJson(j);
  n->RequireObject();
  for (const auto& [key, value] : n->value().items()) {
    if (!j.contains(key))
      n->At(key).Fail("unknown acquisition parameter (turns, frames_per_turn, validation_turns, "
                      "validation_locations, validation_seed, start_angle, speed, keep_volumes)");
    j[key] = value;
  }
  try {
    return MarkerParamsFromJson(j);
  } catch (const std::invalid_argument& e) {
    n->Fail(e.what());
  }
}

MarkerTwinConfig ReadTwin(const std::optional<JsonNode>& n) {
  MarkerTwinConfig c;
  if (!n) return c;
  CheckMembers(*n, {"seed", "manufacturing_peak_mm", "acoustic_peak_mm"});
  if (const auto v = n->Find("seed")) c.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto v = n->Find("manufacturing_peak_mm")) c.manufacturing_peak_mm = v->NumberIn(0, 5, "a peak error in mm");
  if (const auto v = n->Find("acoustic_peak_mm")) c.acoustic_peak_mm = v->NumberIn(0, 5, "a peak shift in mm");
  return c;
}

SimRidgeSourceConfig ReadRidgeSource(const JsonNode& n) {
  SimRidgeSourceConfig c;
  CheckMembers(n, {"name", "backend", "ridge_noise_mm", "axis_noise_rad", "sleeve_radius_mm", "seed", "sim"});
  if (const auto v = n.Find("ridge_noise_mm")) c.ridge_noise_mm = v->NumberIn(0, 10, "a ridge noise in mm");
  if (const auto v = n.Find("axis_noise_rad")) c.axis_noise_rad = v->NumberIn(0, 0.5, "an axis noise in rad");
  if (const auto v = n.Find("sleeve_radius_mm")) c.sleeve_radius_mm = v->NumberIn(0, 50, "a sleeve radius in mm");
  if (const auto v = n.Find("seed")) c.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto sim = n.Find("sim")) {
    CheckMembers(*sim, {"absent", "stop_answering_after", "dropout"});
    if (const auto v = sim->Find("absent")) c.absent = v->Bool();
    if (const auto v = sim->Find("stop_answering_after"))
      c.stop_answering_after = v->IntIn(0, 1 << 30, "a count of frames (0 = never)");
    if (const auto v = sim->Find("dropout")) c.dropout = v->NumberIn(0, 0.99, "a dropout probability");
  }
  return c;
}

// "volume_twin": {"probe": "x4-volume", "depth_mm": 90, "elevation_opening_deg": 40,
//                 "elevation_aperture_mm": 16, "elevation_near_fwhm_mm": 0.5, "roi_voxels": [80, 48, 96],
//                 "instrument_seed": 1, "scan_seed": 1, "noise": 0.004,
//                 "stated_ridge_noise_mm": 0.15, "min_ridge_height_mm": 0.15,
//                 "surface_radius_mm": 1.7, "max_residual_mm": 0.4,
//                 "prior_sigma_mm": 2}, each optional but the object.
VolumeRidgeSourceConfig ReadVolumeRidgeSource(const JsonNode& n, const MarkerTwin& twin, const fs::path& fixtures_root) {
  CheckMembers(n, {"probe", "depth_mm", "elevation_opening_deg", "elevation_aperture_mm", "elevation_near_fwhm_mm",
                   "roi_voxels", "instrument_seed", "scan_seed", "noise", "stated_ridge_noise_mm",
                   "min_ridge_height_mm", "max_residual_mm", "prior_sigma_mm", "surface_radius_mm"});
  std::string probe_id = "x4-volume";
  if (const auto v = n.Find("probe")) probe_id = v->NonEmptyString();
  const fs::path probe_file = fixtures_root / "transducers" / (probe_id + ".json");
  VolumeRidgeSourceConfig c = [&] {
    try {
      return DefaultVolumeRidgeSourceConfig(ReadVolumeProbeFile(probe_file.string()), twin);
    } catch (const std::exception& e) {
      n.At("probe").Fail("probe fixture \"" + probe_id + "\" not usable: " + e.what());
    }
  }();
  if (const auto v = n.Find("depth_mm")) c.probe.depth_mm = v->NumberIn(10, 300, "an imaging depth in mm");
  // The fixture's opening angles and PSF are typical values (its notes); a
  // bench may state its own.
  if (const auto v = n.Find("elevation_opening_deg")) c.probe.elevation_opening_deg = v->NumberIn(1, 170, "an angle in deg");
  if (const auto v = n.Find("elevation_aperture_mm")) c.probe.elevation_aperture_mm = v->NumberIn(1, 100, "an aperture in mm");
  if (const auto v = n.Find("elevation_near_fwhm_mm"))
    c.probe.elevation_near_fwhm_mm = v->NumberIn(0.05, 10, "a PSF width in mm");
  if (const auto v = n.Find("roi_voxels")) {
    v->ArraySize(3);
    for (std::size_t a = 0; a < 3; ++a) c.roi_voxels[a] = v->At(a).IntIn(8, 512, "a voxel count");
  }
  if (const auto v = n.Find("instrument_seed")) c.instrument.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto v = n.Find("scan_seed")) c.scan.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto v = n.Find("noise")) c.scan.noise = v->NumberIn(0, 1, "an electronic noise amplitude");
  if (const auto v = n.Find("stated_ridge_noise_mm"))
    c.stated_ridge_noise_mm = v->NumberIn(0, 10, "a ridge noise in mm");
  if (const auto v = n.Find("min_ridge_height_mm"))
    c.detection.min_height_mm = v->NumberIn(0, 5, "a ridge height in mm");
  if (const auto v = n.Find("max_residual_mm")) c.max_residual_mm = v->NumberIn(0.01, 5, "a residual in mm");
  if (const auto v = n.Find("prior_sigma_mm")) c.prior_sigma_mm = v->NumberIn(0.1, 50, "a sigma in mm");
  if (const auto v = n.Find("surface_radius_mm"))
    c.detection.surface_radius_mm = v->NumberIn(0, 50, "a surface radius in mm");
  return c;
}

void ReadMarkerSection(MarkerRig& rig, const JsonNode& m, const fs::path& fixtures_root) {
  CheckMembers(m, {"shape", "robot", "roll_axis", "T_base_image", "T_wrist_shaft", "marker_offset_mm", "twin", "ridges",
                   "acquisition"});
  const JsonNode robot = m.At("robot");
  rig.robot = robot.NonEmptyString();
  if (!rig.bench.devices.robots.count(rig.robot))
    robot.Fail("\"" + rig.robot + "\" is not a robot of this bench's devices");
  if (!dynamic_cast<const SimRobot*>(rig.bench.devices.robots.at(rig.robot).get()))
    robot.Fail("\"" + rig.robot + "\" is not simulated: the marker bench needs the marker twin, which a real robot cannot hold");
  const JsonNode roll = m.At("roll_axis");
  rig.roll_axis = roll.NonEmptyString();
  if (!rig.bench.devices.axes.count(rig.roll_axis) ||
      !dynamic_cast<const RotaryAxis*>(rig.bench.devices.axes.at(rig.roll_axis).get()))
    roll.Fail("\"" + rig.roll_axis + "\" is not a rotary_axis of this bench's devices");
  if (!rig.bench.carriages.count(rig.roll_axis))
    roll.Fail("\"" + rig.roll_axis + "\" is not simulated: the marker twin needs the true roll");

  const JsonNode shape = m.At("shape");
  rig.shape_id = shape.NonEmptyString();
  MarkerShape design = ReadBenchFixture(
      shape, fixtures_root, "markers", "marker shape", [](const fs::path& f) { return ReadMarkerShapeFile(f.string()); },
      &rig.shape_file);
  rig.placement.T_base_image = ReadRotationVectorPose(m.At("T_base_image"));
  rig.placement.T_wrist_shaft = ReadRotationVectorPose(m.At("T_wrist_shaft"));
  if (const auto v = m.Find("marker_offset_mm")) rig.marker_offset_mm = v->NumberIn(-100, 100, "an offset in mm");
  rig.twin = std::make_shared<const MarkerTwin>(std::move(design), ReadTwin(m.Find("twin")));
  rig.acquisition = ReadAcquisition(m.Find("acquisition"));

  const JsonNode ridges = m.At("ridges");
  ridges.RequireObject();
  const std::string name = ridges.At("name").NonEmptyString();
  const std::string backend = ridges.Find("backend") ? ridges.At("backend").String() : "sim";
  if (backend == "sim") {
    rig.ridges = std::make_shared<SimRidgeSource>(name, rig.twin, ReadRidgeSource(ridges));
  } else if (backend == "volume-twin") {
    CheckMembers(ridges, {"name", "backend", "volume_twin"});
    rig.ridges = std::make_shared<VolumeRidgeSource>(
        name, rig.twin, ReadVolumeRidgeSource(ridges.At("volume_twin"), *rig.twin, fixtures_root));
  } else {
    ridges.At("backend").Fail("backend \"" + backend + "\" is not available for the ridge source (sim: the "
                              "ridge-level model; volume-twin: volumes rendered and measured by the tracker)");
  }
  try {
    rig.ridges->configure();
  } catch (const DeviceError& e) {
    ridges.Fail(std::string("device not available: ") + e.what());
  }
}

}  // namespace

MarkerRig LoadMarkerRigJson(const json& j, const std::string& source, const fs::path& fixtures_root) {
  MarkerRig rig;
  rig.bench = LoadBenchJson(j, source);
  ReadBenchSection(j, source, "marker", [&](const JsonNode& m) { ReadMarkerSection(rig, m, fixtures_root); });
  return rig;
}

MarkerRig LoadMarkerRig(const fs::path& bench_file, const fs::path& fixtures_root) {
  return LoadBenchRig(bench_file, [&](const json& j, const std::string& source) {
    return LoadMarkerRigJson(j, source, fixtures_root);
  });
}

// ---------------------------------------------------------------- protocol

namespace {

// Frames of one location: the turns span exactly `turns` (first and last
// frame `turns` apart), so the calibration's folds are whole turns.
int FrameCount(double turns, int frames_per_turn) {
  return static_cast<int>(std::lround(turns * frames_per_turn)) + 1;
}

double RollStep(const MarkerParams& p) { return 2 * kPi / p.frames_per_turn; }

std::string DescribeLocation(const MarkerLocation& w) {
  char b[96];
  std::snprintf(b, sizeof b, "(x %.4g, z %.4g, phi %.4g deg)", w.x, w.z, w.phi / kDeg);
  return b;
}

}  // namespace

Protocol MakeMarkerProtocol(const MarkerParams& p, const std::string& roll_axis, const Axis& axis) {
  MarkerParamsFromJson(ToJson(p));  // the same checks as a file's
  Protocol proto{"marker-shape-calibration", ToJson(p), {}};
  const AxisLimits& l = axis.limits();
  const double turns = std::max(p.turns, p.validation_turns);
  const double end = p.start_angle + (FrameCount(turns, p.frames_per_turn) - 1) * RollStep(p);
  if (!(p.start_angle >= l.soft_min && end <= l.soft_max)) {
    std::ostringstream m;
    m << "marker acquisition: " << turns << " turns from " << p.start_angle << " rad end at " << end
      << " rad, outside the soft limits [" << l.soft_min << ", " << l.soft_max << "] rad of " << roll_axis
      << " (lower turns or start_angle)";
    throw std::invalid_argument(m.str());
  }
  proto.steps.push_back({.kind = StepKind::home, .device = roll_axis});
  const auto add = [&](const char* set, const std::vector<MarkerLocation>& where) {
    for (std::size_t i = 0; i < where.size(); ++i) {
      const MarkerLocation& w = where[i];
      proto.steps.push_back({.kind = StepKind::checkpoint,
                             .text = std::string(set) + " location " + std::to_string(i) + " " + DescribeLocation(w)});
      proto.steps.push_back({.kind = StepKind::move, .device = roll_axis, .target = p.start_angle, .speed = p.speed});
      proto.steps.push_back({.kind = StepKind::acquire, .device = kMarkerTurnDevice, .axis = roll_axis,
                             .tags = {{"set", set}, {"index", i}, {"x", w.x}, {"z", w.z}, {"phi", w.phi}}});
    }
  };
  add(kCalibrationSet, PaperMarkerLocations());
  add(kValidationSet, HeldOutMarkerLocations(p));
  return proto;
}

fs::path MarkerRunLog(const fs::path& run_dir) { return RunLogIn(run_dir); }
fs::path MarkerRunRecording(const fs::path& run_dir) { return run_dir / "ridges.json"; }
fs::path MarkerRunVolumes(const fs::path& run_dir) { return run_dir / "volumes"; }

namespace {

fs::path LocationFile(const fs::path& run_dir, const std::string& set, int index) {
  char b[64];
  std::snprintf(b, sizeof b, "%s-%02d.json", set.c_str(), index);
  return run_dir / "locations" / b;
}

// Roll moves inside a location are keyed apart from the runner's own moves
// (keyed by step index): (step + 1) in the high bits, the frame below.
uint64_t FrameKey(uint64_t step, int frame) { return ((step + 1) << 24) | static_cast<uint64_t>(frame); }

// The acquire steps' device: places the shaft, turns the marker frame by
// frame and writes the location's recording before the runner logs the
// sample ("measured" = the number of frames).
class MarkerTurnDevice final : public PositionReference {
 public:
  MarkerTurnDevice(MarkerRig& rig, const Protocol& protocol, const MarkerParams& params, fs::path run_dir,
                   Provenance provenance, MarkerProgress progress)
      : PositionReference(kMarkerTurnDevice),
        rig_(rig),
        protocol_(protocol),
        params_(params),
        run_dir_(std::move(run_dir)),
        provenance_(std::move(provenance)),
        progress_(std::move(progress)) {}

  double measure(uint64_t k) override {
    require_active("turn the marker");
    const json& tags = protocol_.steps.at(k).tags;
    const std::string set = tags.at("set").get<std::string>();
    const int index = tags.at("index").get<int>();
    const MarkerLocation where{tags.at("x").get<double>(), tags.at("z").get<double>(), tags.at("phi").get<double>()};
    const fs::path file = LocationFile(run_dir_, set, index);
    fs::remove(file);  // from a process that died before logging it: recorded again

    rig_.bench.devices.robots.at(rig_.robot)->move_cartesian(rig_.placement.WristTarget(where));
    double true_t = 0;
    const MarkerLocation true_where = rig_.TrueLocation(&true_t);
    const Axis& roll = rig_.bench.devices.axis(rig_.roll_axis);
    const int frames = FrameCount(set == kCalibrationSet ? params_.turns : params_.validation_turns,
                                  params_.frames_per_turn);
    LocationRecording recording{where, {}};
    if (params_.keep_volumes) {
      recording = RecordVolumes(k, set, index, where, true_where, true_t, frames);
    } else {
      recording.samples.reserve(static_cast<std::size_t>(frames));
      for (int j = 0; j < frames; ++j) {
        TurnTo(k, j);
        // The reading is the axis' step count; the truth its carriage.
        const RidgeObservation o = rig_.ridges->Observe(true_where, rig_.TrueRoll(), true_t, FrameKey(k, j));
        recording.samples.push_back({roll.position(), 0, o.l});
      }
      rig_.ridges->FinishTurn(recording);  // a volume source measures the turn it imaged
    }
    const int measured = Measured(recording);
    RidgeRecording one = Header();
    (set == kCalibrationSet ? one.calibration : one.validation).push_back(std::move(recording));
    WriteRidgeRecording(file, one);
    if (progress_) {
      const std::size_t total = set == kCalibrationSet ? PaperMarkerLocations().size()
                                                       : static_cast<std::size_t>(params_.validation_locations);
      progress_(set + " location " + std::to_string(index + 1) + "/" + std::to_string(total) + " " +
                DescribeLocation(where) + ": " + std::to_string(frames) + " frames" +
                (params_.keep_volumes ? ", " + std::to_string(measured) + " with every ridge, volumes kept" : ""));
    }
    return frames;
  }

  // Frame j of the turn: the roll axis at its angle (frame 0: the start).
  void TurnTo(uint64_t k, int j) {
    if (j == 0) return;
    rig_.bench.devices.axis(rig_.roll_axis)
        .move_absolute(params_.start_angle + j * RollStep(params_), {.speed = params_.speed, .key = FrameKey(k, j)});
  }

  // keep_volumes: per frame the volume the source images, quantised to the
  // scanner's 8 bits and written compressed, with the location's manifest;
  // then the turn tracked in exactly those voxels, with the manifest's
  // settings, as cal-marker calibrate --volumes tracks them read back from
  // the files. A folder left by a process that died before logging the
  // location is recorded again.
  LocationRecording RecordVolumes(uint64_t k, const std::string& set, int index, const MarkerLocation& where,
                                  const MarkerLocation& true_where, double true_t, int frames) {
    auto& source = dynamic_cast<VolumeRidgeSource&>(*rig_.ridges);
    const fs::path dir = MarkerRunVolumes(run_dir_) / VolumeLocationFolder(set, index);
    fs::remove_all(dir);
    fs::create_directories(dir);
    VolumeLocationManifest m = ManifestHeader(set, index, where, FrameKey(k, 0));
    std::vector<Volume> volumes;
    volumes.reserve(std::size_t(frames));
    const Axis& roll = rig_.bench.devices.axis(rig_.roll_axis);
    for (int j = 0; j < frames; ++j) {
      TurnTo(k, j);
      Volume v = source.Render(true_where, rig_.TrueRoll(), true_t, FrameKey(k, j)).volume;
      for (float& g : v.data) g = float(std::clamp(std::round(double(g)), 0.0, 255.0));  // as MET_UCHAR stores it
      const std::string file = VolumeFrameFile(j);
      WriteVolumeFile(v, (dir / file).string(), VolumeFileType::kUchar, {}, MetaCompression::kZlib);
      if (j == 0) m.size = v.size, m.spacing = v.spacing, m.origin_im = v.origin;
      m.frames.push_back({file, roll.position(), 0, j / source.config().probe.volume_rate_hz});
      volumes.push_back(std::move(v));
    }
    WriteVolumeManifest(dir, m);
    if (!solver_) solver_.emplace(rig_.twin->design());
    return TrackRecordedLocation(*solver_, m, [&](std::size_t f) { return volumes.at(f); }).recording;
  }

  // What a reader needs to track the location's volumes: the probe's apex,
  // the shaft's direction, the source's detection settings and prior, and
  // the segmentation seed (the turn's first frame key).
  VolumeLocationManifest ManifestHeader(const std::string& set, int index, const MarkerLocation& where,
                                        uint64_t seed) const {
    const auto& source = dynamic_cast<const VolumeRidgeSource&>(*rig_.ridges);
    const VolumeRidgeSourceConfig& c = source.config();
    VolumeLocationManifest m;
    m.set = set;
    m.index = index;
    m.where = where;
    m.shape_id = rig_.shape_id;
    m.ridges = rig_.twin->design().ridges();
    m.ridge_noise_mm = source.stated_ridge_noise_mm();
    m.probe_id = c.probe.id;
    m.apex_im = c.probe.apex_im;
    m.tip_direction_im = VolumeRidgeSource::ShaftDirection(where);
    m.shaft_radius_mm = c.instrument.shaft_radius_mm;
    if (std::isfinite(c.detection.surface_radius_mm)) m.tracking.surface_radius_mm = c.detection.surface_radius_mm;
    m.tracking.min_ridge_height_mm = c.detection.min_height_mm;
    m.tracking.max_residual_mm = c.max_residual_mm;
    m.tracking.prior_sigma_mm = c.prior_sigma_mm;
    m.tracking.prior_margin_mm = c.prior_margin_mm;
    m.tracking.seed = seed;
    return m;
  }

  static int Measured(const LocationRecording& r) {
    int count = 0;
    for (const RidgeSample& s : r.samples) count += s.l.allFinite() ? 1 : 0;
    return count;
  }

  RidgeRecording Header() const {
    RidgeRecording r;
    r.shape_id = rig_.shape_id;
    r.shape_fixture = rig_.shape_file.string();
    r.ridges = rig_.twin->design().ridges();
    r.ridge_noise_mm = rig_.ridges->stated_ridge_noise_mm();
    r.provenance = provenance_;
    return r;
  }

 protected:
  // The robot and the ridge source are not step devices: they come up and
  // go down with this device, so a failed run leaves them inactive.
  void on_activate() override {
    for (Device* d : {static_cast<Device*>(rig_.bench.devices.robots.at(rig_.robot).get()),
                      static_cast<Device*>(rig_.ridges.get())}) {
      if (d->lifecycle() == Lifecycle::unconfigured) d->configure();
      if (d->lifecycle() == Lifecycle::inactive) d->activate();
    }
  }
  void on_deactivate() override {
    for (Device* d : {static_cast<Device*>(rig_.bench.devices.robots.at(rig_.robot).get()),
                      static_cast<Device*>(rig_.ridges.get())}) {
      if (d->lifecycle() == Lifecycle::active) d->deactivate();
    }
  }

 private:
  MarkerRig& rig_;
  const Protocol& protocol_;
  MarkerParams params_;
  fs::path run_dir_;
  Provenance provenance_;
  MarkerProgress progress_;
  std::optional<PoseSolver> solver_;  // the design's, built at the first kept turn
};

Provenance RunProvenance(const MarkerRig& rig, const RunInfo& info) {
  ProvenanceRequest request;
  request.tool = "calbench marker bench";
  if (!info.tool_version.empty()) request.tool_version = info.tool_version;
  request.operator_name = info.operator_name;
  if (!info.bench_file.empty() && fs::exists(info.bench_file)) request.inputs.push_back(info.bench_file);
  request.inputs.push_back(rig.shape_file);
  request.fixture_ids = {rig.shape_id};
  return MakeProvenance(request);
}

RunResult Run(MarkerRig& rig, const MarkerParams& params, const fs::path& run_dir, const RunInfo& info,
              RunControl& control, const MarkerProgress& progress, bool resume) {
  const Protocol protocol = MakeMarkerProtocol(params, rig.roll_axis, rig.bench.devices.axis(rig.roll_axis));
  CheckRunFolder(run_dir, resume);
  if (params.keep_volumes && !dynamic_cast<const VolumeRidgeSource*>(rig.ridges.get()))
    throw ProtocolError("keep_volumes: the ridge source " + rig.ridges->name() +
                        " images no volumes (it needs the bench's \"ridges\" backend \"volume-twin\")");
  fs::create_directories(run_dir / "locations");
  const RunResult r =
      RunWithDevice(resume, protocol, rig.bench.devices, info, run_dir, control,
                    std::make_shared<MarkerTurnDevice>(rig, protocol, params, run_dir, RunProvenance(rig, info), progress));
  WriteMarkerRecording(run_dir);
  return r;
}

}  // namespace

RunResult StartMarkerRun(MarkerRig& rig, const MarkerParams& params, const fs::path& run_dir, const RunInfo& info,
                         RunControl& control, const MarkerProgress& progress) {
  return Run(rig, params, run_dir, info, control, progress, /*resume=*/false);
}

RunResult ResumeMarkerRun(MarkerRig& rig, const MarkerParams& params, const fs::path& run_dir, const RunInfo& info,
                          RunControl& control, const MarkerProgress& progress) {
  return Run(rig, params, run_dir, info, control, progress, /*resume=*/true);
}

MarkerParams MarkerParamsFromRun(const fs::path& run_dir) {
  return ParseProtocolParameters(MarkerRunLog(run_dir), "marker-shape-calibration", "a marker shape calibration",
                                 MarkerParamsFromJson);
}

RidgeRecording WriteMarkerRecording(const fs::path& run_dir) {
  const fs::path log = MarkerRunLog(run_dir);
  const RunLogContents c = ReadRunLog(log);
  RidgeRecording out;
  bool have_header = false;
  for (size_t i = 0; i < c.records.size(); ++i) {
    const json& r = c.records[i];
    if (r.at("type") != "sample" || r.at("device") != kMarkerTurnDevice) continue;
    const json& tags = r.at("tags");
    if (!tags.contains("set") || !tags.at("set").is_string() || !tags.contains("index") ||
        !tags.at("index").is_number_integer())
      throw RunLogError(RunLogPlace(log, c.lines[i]) + ": marker location sample without tags set and index");
    const std::string set = tags.at("set").get<std::string>();
    const fs::path file = LocationFile(run_dir, set, tags.at("index").get<int>());
    RidgeRecording one;
    try {
      one = ReadRidgeRecording(file);
    } catch (const std::exception& e) {
      throw RunLogError(RunLogPlace(log, c.lines[i]) + ": the location it records is unreadable: " + e.what());
    }
    if (!have_header) {
      out = one;
      out.calibration.clear();
      out.validation.clear();
      have_header = true;
    }
    for (LocationRecording& l : one.calibration) out.calibration.push_back(std::move(l));
    for (LocationRecording& l : one.validation) out.validation.push_back(std::move(l));
  }
  if (!have_header) return out;  // nothing recorded yet: no recording file
  const WriteResult w = WriteRidgeRecording(MarkerRunRecording(run_dir), out, {.force = true});
  // A derived file, rebuilt from the log and the location files: no backup.
  if (w.backup) fs::remove(*w.backup);
  return out;
}

}  // namespace calbench::rigs
