#include "rigs/protocol/bench.h"

#include <set>

#include "libcal/io/document_error.h"
#include "libcal/io/sha256.h"
#include "rigs/gpiod/gpiod_stage.h"

namespace calbench::rigs {

namespace {

using nlohmann::json;

// A JSON value and where it is, for error messages.
class Node {
 public:
  Node(const json& j, std::string path, const std::string& source)
      : j_(j), path_(std::move(path)), source_(source) {}

  [[noreturn]] void fail(const std::string& m) const {
    throw BenchError(source_ + ": " + (path_.empty() ? "/" : path_) + ": " + m);
  }
  bool has(const std::string& key) const { return j_.is_object() && j_.contains(key); }
  Node at(const std::string& key) const {
    if (!has(key)) fail("missing \"" + key + "\"");
    return {j_.at(key), path_ + "/" + key, source_};
  }
  Node at(size_t i) const {
    if (!j_.is_array() || i >= j_.size()) fail("missing element " + std::to_string(i));
    return {j_.at(i), path_ + "/" + std::to_string(i), source_};
  }
  double number() const {
    if (!j_.is_number()) fail("expected a number");
    return j_.get<double>();
  }
  double number(const std::string& key, double fallback) const {
    return has(key) ? at(key).number() : fallback;
  }
  double number(const std::string& key) const { return at(key).number(); }
  // A physical magnitude that cannot be negative (a time, a noise sigma).
  double nonnegative(const std::string& key, double fallback) const {
    const double v = number(key, fallback);
    if (!(v >= 0)) at(key).fail("expected a number >= 0, got " + j_.at(key).dump());
    return v;
  }
  int64_t integer(const std::string& key, int64_t fallback) const {
    if (!has(key)) return fallback;
    if (!j_.at(key).is_number_integer()) at(key).fail("expected an integer");
    return j_.at(key).get<int64_t>();
  }
  bool boolean(const std::string& key, bool fallback) const {
    if (!has(key)) return fallback;
    if (!j_.at(key).is_boolean()) at(key).fail("expected true or false");
    return j_.at(key).get<bool>();
  }
  std::string string(const std::string& key) const {
    const Node n = at(key);
    if (!n.j_.is_string()) n.fail("expected a string");
    return n.j_.get<std::string>();
  }
  std::string string(const std::string& key, const std::string& fallback) const {
    return has(key) ? string(key) : fallback;
  }
  size_t size(size_t expected) const {
    if (!j_.is_array() || j_.size() != expected)
      fail("expected an array of " + std::to_string(expected));
    return expected;
  }
  // Refuses a member not in `allowed` (CheckMembers: "unexpected member ...
  // (a typo?)"), so that a typo never falls back to a default silently.
  void members(std::initializer_list<std::string_view> allowed) const {
    try {
      CheckMembers(JsonNode(j_, source_, path_), allowed);
    } catch (const DocumentError& e) {
      throw BenchError(e.what());
    }
  }
  const json& raw() const { return j_; }
  const std::string& path() const { return path_; }
  const std::string& source() const { return source_; }

 private:
  const json& j_;
  std::string path_;
  const std::string& source_;
};

StepperConfig ParseCalibration(const Node& d) {
  StepperConfig c;
  c.steps_per_unit = d.number("steps_per_unit");
  const Node soft = d.at("soft_limits");
  soft.size(2);
  c.limits = {soft.at(0).number(), soft.at(1).number(), d.number("max_speed"), d.number("max_accel")};
  c.settle_time_s = d.nonnegative("settle_time_s", 0);
  if (d.has("homing")) {
    const Node h = d.at("homing");
    h.members({"direction", "seek_speed", "approach_speed", "backoff", "retract", "max_seek", "home_position"});
    HomingConfig& o = c.homing;
    o.direction = static_cast<int>(h.integer("direction", o.direction));
    o.seek_speed = h.number("seek_speed", o.seek_speed);
    o.approach_speed = h.number("approach_speed", o.approach_speed);
    o.backoff = h.number("backoff", o.backoff);
    o.retract = h.number("retract", o.retract);
    o.max_seek = h.number("max_seek", o.max_seek);
    o.home_position = h.number("home_position", o.home_position);
  }
  if (d.has("backlash_compensation")) {
    const Node b = d.at("backlash_compensation");
    b.members({"enabled", "final_direction", "takeup"});
    c.backlash = {b.boolean("enabled", false),
                  static_cast<int>(b.integer("final_direction", 1)), b.number("takeup", 0)};
  }
  return c;
}

SimStageConfig ParseSimStage(const Node& s, double calibrated_steps_per_unit) {
  s.members({"steps_per_unit", "backlash", "speed_limit", "lost_step_fraction", "position_noise", "home_switch",
             "home_side", "limit_min", "limit_max", "start_position", "estop", "estop_after_steps", "absent", "seed"});
  SimStageConfig p;
  p.steps_per_unit = s.number("steps_per_unit", calibrated_steps_per_unit);
  p.backlash = s.nonnegative("backlash", 0);
  p.speed_limit = s.nonnegative("speed_limit", 0);
  p.lost_step_fraction = s.number("lost_step_fraction", 1);
  p.position_noise = s.nonnegative("position_noise", 0);
  p.home_switch = s.number("home_switch", 0);
  p.home_side = static_cast<int>(s.integer("home_side", -1));
  p.limit_min = s.number("limit_min", p.limit_min);
  p.limit_max = s.number("limit_max", p.limit_max);
  p.start_position = s.number("start_position", 0);
  p.estop = s.boolean("estop", false);
  p.estop_after_steps = s.integer("estop_after_steps", 0);
  p.absent = s.boolean("absent", false);
  p.seed = static_cast<uint64_t>(s.integer("seed", 1));
  return p;
}

GpiodStageConfig ParseGpiod(const Node& g) {
  g.members({"chip", "lines", "active_low", "pulse"});
  GpiodStageConfig c;
  c.chip = g.string("chip");
  const Node lines = g.at("lines");
  lines.members({"step", "dir", "enable", "limit_min", "limit_max", "home", "estop"});
  const auto line = [&](const char* key) {
    const int64_t v = lines.integer(key, -1);
    if (v < 0) lines.at(key).fail("expected a line offset >= 0");
    return static_cast<unsigned>(v);
  };
  c.lines = {line("step"), line("dir"), line("enable"), line("limit_min"), line("limit_max"),
             line("home"), line("estop")};
  if (g.has("active_low")) {
    const Node al = g.at("active_low");
    if (!al.raw().is_array()) al.fail("expected an array of line names");
    for (const json& n : al.raw()) {
      const std::string name = n.is_string() ? n.get<std::string>() : "";
      if (!c.set_active_low(name)) al.fail("unknown line name \"" + name + "\"");
    }
  }
  if (g.has("pulse")) {
    const Node p = g.at("pulse");
    p.members({"step_high_ns", "step_low_ns", "dir_setup_ns"});
    c.pulse.step_high = Nanos{p.integer("step_high_ns", c.pulse.step_high.count())};
    c.pulse.step_low = Nanos{p.integer("step_low_ns", c.pulse.step_low.count())};
    c.pulse.dir_setup = Nanos{p.integer("dir_setup_ns", c.pulse.dir_setup.count())};
  }
  return c;
}

template <class Base>
void AddStage(Bench& b, const std::string& name, const Node& d, const std::string& backend) {
  // Both back-ends' sections may stand in a file; "backend" chooses one.
  d.members({"type", "backend", "calibration_id", "steps_per_unit", "soft_limits", "max_speed", "max_accel",
             "settle_time_s", "homing", "backlash_compensation", "sim", "gpiod"});
  const StepperConfig cal = ParseCalibration(d);
  std::shared_ptr<Axis> axis;
  try {
    if (backend == "sim") {
      static const json kNoFaults = json::object();
      const Node sim = d.has("sim") ? d.at("sim") : Node(kNoFaults, d.path() + "/sim", d.source());
      auto stage = MakeSimStage<Base>(name, cal, ParseSimStage(sim, cal.steps_per_unit),
                                      b.devices.clock);
      b.carriages[name] = stage.carriage;
      axis = std::move(stage.axis);
    } else {
      axis = std::make_shared<StepperAxis<Base>>(
          name, cal, MakeGpiodStepDriver(name, ParseGpiod(d.at("gpiod")), b.devices.clock),
          b.devices.clock);
    }
  } catch (const DeviceError& e) {
    d.fail(e.what());
  }
  b.devices.axes[name] = axis;
}

void AddInterferometer(Bench& b, const std::string& name, const Node& d) {
  d.members({"type", "backend", "calibration_id", "measures", "noise", "seed"});
  const std::string axis = d.string("measures");
  if (!b.carriages.count(axis))
    d.at("measures").fail("\"" + axis + "\" is not a simulated axis of this bench "
                          "(a simulated interferometer can only observe a simulated stage)");
  b.measures[name] = axis;
  b.devices.references[name] = std::make_shared<SimInterferometer>(
      name, b.carriages.at(axis), d.nonnegative("noise", 0), static_cast<uint64_t>(d.integer("seed", 1)));
}

Joints ParseJoints(const Node& n) {
  n.size(6);
  Joints q;
  for (size_t k = 0; k < 6; ++k) q[static_cast<int>(k)] = n.at(k).number();
  return q;
}

void AddRobot(Bench& b, const std::string& name, const Node& d) {
  d.members({"type", "backend", "calibration_id", "dh", "joint_min", "joint_max", "joint_offset_error", "start",
             "max_joint_speed", "encoder_noise", "repeatability", "absent", "seed"});
  SimRobotConfig c;
  const Node dh = d.at("dh");
  dh.size(6);
  for (size_t k = 0; k < 6; ++k) {
    const Node l = dh.at(k);
    l.size(4);
    c.dh[k] = {l.at(0).number(), l.at(1).number(), l.at(2).number(), l.at(3).number()};
  }
  if (d.has("joint_min")) c.joint_min = ParseJoints(d.at("joint_min"));
  if (d.has("joint_max")) c.joint_max = ParseJoints(d.at("joint_max"));
  if (d.has("joint_offset_error")) c.joint_offset_error = ParseJoints(d.at("joint_offset_error"));
  if (d.has("start")) c.start = ParseJoints(d.at("start"));
  c.max_joint_speed = d.number("max_joint_speed", c.max_joint_speed);
  c.encoder_noise = d.nonnegative("encoder_noise", 0);
  c.repeatability = d.nonnegative("repeatability", c.repeatability);
  c.absent = d.boolean("absent", false);
  c.seed = static_cast<uint64_t>(d.integer("seed", 1));
  b.devices.robots[name] = std::make_shared<SimRobot>(name, c, b.devices.clock);
}

void AddCamera(Bench& b, const std::string& name, const Node& d, const std::string& backend) {
  d.members({"type", "backend", "device", "width", "height", "nominal_focal_px"});
  BenchCamera c;
  c.simulated = backend == "sim";
  if (!c.simulated && backend != "v4l2" && backend != "image_sequence")
    d.at("backend").fail("backend \"" + backend + "\" is not available for a camera (sim, v4l2, image_sequence)");
  c.capture = {name, backend, c.simulated ? d.string("device", "") : d.string("device"),
               static_cast<int>(d.integer("width", 0)), static_cast<int>(d.integer("height", 0))};
  c.nominal_focal_px = c.simulated ? d.number("nominal_focal_px", 0) : d.number("nominal_focal_px");
  if (!c.simulated && c.nominal_focal_px <= 0) d.at("nominal_focal_px").fail("expected a focal length > 0 (px)");
  b.cameras[name] = c;
}

void AddDevice(Bench& b, const std::string& name, const Node& d) {
  const std::string type = d.string("type");
  const std::string backend = d.string("backend");
  if (type == "camera") return AddCamera(b, name, d, backend);
  const bool stage = type == "linear_axis" || type == "rotary_axis";
  if (backend != "sim" && !(stage && backend == "gpiod"))
    d.at("backend").fail("backend \"" + backend + "\" is not available for a " + type +
                         " (sim" + (stage ? ", gpiod)" : ")"));
  if (d.has("calibration_id")) b.devices.calibration_ids[name] = d.string("calibration_id");
  if (type == "linear_axis") return AddStage<LinearAxis>(b, name, d, backend);
  if (type == "rotary_axis") return AddStage<RotaryAxis>(b, name, d, backend);
  if (type == "interferometer") return AddInterferometer(b, name, d);
  if (type == "robot") return AddRobot(b, name, d);
  if (type == "digital_input" || type == "digital_output") {
    d.members({"type", "backend", "calibration_id"});
    b.devices.lines[name] = std::make_shared<SimDigitalLine>(
        name, type == "digital_input" ? DigitalLine::Direction::input : DigitalLine::Direction::output);
    return;
  }
  d.at("type").fail("unknown device type \"" + type + "\"");
}

// A device's string member where only its value matters for ordering or
// the clock choice: "" when absent or not a string (AddDevice names a
// member of the wrong type; nlohmann's value() would throw unnamed).
std::string LooseString(const nlohmann::json& device, const char* key) {
  if (!device.is_object() || !device.contains(key) || !device[key].is_string()) return "";
  return device[key].get<std::string>();
}

std::shared_ptr<Clock> MakeClock(const Node& root) {
  bool all_sim = true;
  for (const auto& [name, d] : root.at("devices").raw().items())
    all_sim &= LooseString(d, "backend") == "sim";
  const std::string kind = root.string("clock", all_sim ? "sim" : "steady");
  if (kind == "sim") {
    if (!all_sim) root.at("clock").fail("a simulated clock cannot drive hardware devices");
    return std::make_shared<SimClock>();
  }
  if (kind != "steady") root.at("clock").fail("expected \"sim\" or \"steady\"");
  return std::make_shared<SteadyClock>();
}

// Order matters: an interferometer refers to the stage it observes.
void AddDevices(Bench& b, const Node& root) {
  const Node devices = root.at("devices");
  if (!devices.raw().is_object()) devices.fail("expected an object of devices");
  for (int pass = 0; pass < 2; ++pass) {
    for (const auto& [name, d] : devices.raw().items()) {
      const bool reference = LooseString(d, "type") == "interferometer";
      if (reference == (pass == 1)) AddDevice(b, name, devices.at(name));
    }
  }
}

void ConfigureAll(Bench& b, const Node& root) {
  for (const auto& [name, device] : b.devices.all()) {
    try {
      device->configure();
    } catch (const DeviceError& e) {
      root.at("devices").at(name).fail(std::string("device not available: ") + e.what());
    }
  }
}

}  // namespace

std::string Bench::reference_for(const std::string& axis) const {
  for (const auto& [reference, measured] : measures)
    if (measured == axis) return reference;
  throw BenchError(source + ": no reference measurement (interferometer) measures \"" + axis + "\"");
}

Bench LoadBenchJson(const nlohmann::json& j, const std::string& source, const BenchOptions& o) {
  Bench b;
  b.source = source;
  const Node root(j, "", b.source);
  if (!j.is_object()) root.fail("expected a JSON object");
  b.name = root.string("bench");
  b.devices.clock = MakeClock(root);
  AddDevices(b, root);
  if (o.configure) ConfigureAll(b, root);
  return b;
}

std::filesystem::path ResolveBenchFile(const std::string& arg,
                                       const std::filesystem::path& fixtures_root) {
  namespace fs = std::filesystem;
  const bool is_path = arg.find('/') != std::string::npos || arg.ends_with(".json");
  const fs::path file = is_path ? fs::path(arg) : fixtures_root / "benches" / (arg + ".json");
  if (fs::is_regular_file(file)) return file;
  if (fs::is_directory(file)) throw BenchError(file.string() + ": is a directory, not a bench file");
  if (is_path) throw BenchError(file.string() + ": no such bench file");
  std::set<std::string> known;
  std::error_code ec;
  for (const fs::directory_entry& e : fs::directory_iterator(fixtures_root / "benches", ec))
    if (e.path().extension() == ".json") known.insert(e.path().stem().string());
  std::string ids;
  for (const std::string& id : known) ids += (ids.empty() ? "" : ", ") + id;
  throw BenchError("bench \"" + arg + "\": neither a bench file nor a bench id (no " +
                   file.string() + "; ids: " + (ids.empty() ? "none found" : ids) +
                   "; a path needs a '/' or the .json suffix)");
}

BenchFile ReadBenchFile(const std::filesystem::path& file) {
  if (std::filesystem::is_directory(file))
    throw BenchError(file.string() + ": is a directory, not a bench file");
  BenchFile f;
  f.source = file.string();
  try {
    f.json = ReadJsonFile(f.source);
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  }
  f.sha256 = Sha256File(file);
  return f;
}

Bench LoadBench(const BenchFile& file, const BenchOptions& o) {
  Bench b = LoadBenchJson(file.json, file.source, o);
  b.sha256 = file.sha256;
  return b;
}

Bench LoadBench(const std::filesystem::path& file, const BenchOptions& o) { return LoadBench(ReadBenchFile(file), o); }

std::filesystem::path RunLogIn(const std::filesystem::path& run_dir) { return run_dir / "run.jsonl"; }

void CheckRunFolder(const std::filesystem::path& run_dir, bool resume) {
  if (std::filesystem::exists(run_dir) && !std::filesystem::is_directory(run_dir))
    throw ProtocolError(run_dir.string() + ": is a file, not a run folder; give a folder");
  const bool logged = std::filesystem::exists(RunLogIn(run_dir));
  if (!resume && logged)
    throw ProtocolError(run_dir.string() + ": already holds a run (" + RunLogIn(run_dir).string() +
                        "); continue it with --resume, or give a new folder");
  if (resume && !logged)
    throw ProtocolError(run_dir.string() +
                        ": holds no run to resume (no run.jsonl); start a new run there instead (without --resume)");
}

RunResult RunWithDevice(bool resume, const Protocol& protocol, DeviceSet& devices, const RunInfo& info,
                        const std::filesystem::path& run_dir, RunControl& control,
                        std::shared_ptr<PositionReference> device) {
  const std::string name = device->name();
  devices.references[name] = std::move(device);
  try {
    const RunResult r = resume ? ResumeRun(protocol, devices, info, RunLogIn(run_dir), control)
                               : StartRun(protocol, devices, info, RunLogIn(run_dir), control);
    devices.references.erase(name);
    return r;
  } catch (...) {
    devices.references.erase(name);
    throw;
  }
}

}  // namespace calbench::rigs
