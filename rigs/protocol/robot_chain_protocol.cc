#include "rigs/protocol/robot_chain_protocol.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <optional>
#include <stdexcept>

#include "libcal/chain/evaluation.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "libcal/marker/marker_tracker.h"
#include "libcal/marker/pose_filter.h"
#include "libcal/marker/shape_calibration_document.h"
#include "libcal/io/json_geometry.h"

namespace calbench::rigs {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kPi = std::numbers::pi;
constexpr const char* kProtocolName = "robot-chain";
constexpr const char* kExcludedPrefix = "excluded.pose-";

std::string Fmt(const char* format, double v) {
  char b[64];
  std::snprintf(b, sizeof b, format, v);
  return b;
}

}  // namespace

// ---------------------------------------------------------------- parameters

json ToJson(const RobotChainParams& p) {
  json visits = json::array();
  for (const auto& v : p.visits) visits.push_back(v);
  return {{"poses", p.poses},
          {"rate_hz", p.rate_hz},
          {"centre_mm", p.centre_mm},
          {"pitch_rad", p.pitch_rad},
          {"yaw_rad", p.yaw_rad},
          {"roll_rad", p.roll_rad},
          {"translation_mm", p.translation_mm},
          {"rotation_rad", p.rotation_rad},
          {"visits", visits},
          {"visit_cycles", p.visit_cycles}};
}

RobotChainParams RobotChainParamsFromJson(const json& j) {
  if (!j.is_object()) throw std::invalid_argument("robot-chain trajectory parameters: expected an object");
  const auto bad = [&](const std::string& key, const char* expected) {
    throw std::invalid_argument("robot-chain trajectory parameters: \"" + key + "\" " +
                                (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") + " (expected " +
                                expected + ")");
  };
  const auto number_of = [&](const json& v, const std::string& key, double lo, double hi, const char* expected) {
    if (!v.is_number() || !(v.get<double>() >= lo) || !(v.get<double>() <= hi)) bad(key, expected);
    return v.get<double>();
  };
  const auto number = [&](const char* key, double lo, double hi, const char* expected) {
    if (!j.contains(key)) bad(key, expected);
    return number_of(j.at(key), key, lo, hi, expected);
  };
  const auto integer = [&](const char* key, int lo, int hi, const char* expected) {
    if (!j.contains(key) || !j.at(key).is_number_integer() || j.at(key).get<long long>() < lo ||
        j.at(key).get<long long>() > hi)
      bad(key, expected);
    return j.at(key).get<int>();
  };
  const auto triple = [&](const char* key, double lo, double hi, const char* expected) {
    if (!j.contains(key) || !j.at(key).is_array() || j.at(key).size() != 3) bad(key, expected);
    std::array<double, 3> out{};
    for (std::size_t i = 0; i < 3; ++i) out[i] = number_of(j.at(key)[i], key, lo, hi, expected);
    return out;
  };
  RobotChainParams p;
  p.poses = integer("poses", 0, 10000, "a number of trajectory poses in [0, 10000]");
  p.rate_hz = number("rate_hz", 0.01, 1000, "poses per second in [0.01, 1000]");
  p.centre_mm = triple("centre_mm", -1e4, 1e4, "the centre pose's marker origin [x, y, z] in mm (image frame)");
  p.pitch_rad = number("pitch_rad", -kPi / 2, kPi / 2, "the shaft's pitch in rad, |pitch| <= pi/2");
  p.yaw_rad = number("yaw_rad", -2 * kPi, 2 * kPi, "the shaft's yaw in rad");
  p.roll_rad = number("roll_rad", -2 * kPi, 2 * kPi, "the marker's roll in rad");
  p.translation_mm = triple("translation_mm", 0, 100, "amplitudes [x, y, z] in [0, 100] mm");
  p.rotation_rad = triple("rotation_rad", 0, 1.5, "amplitudes [x, y, z] in [0, 1.5] rad");
  if (!j.contains("visits") || !j.at("visits").is_array()) bad("visits", "an array of [dx, dy, dz, rx, ry, rz]");
  for (const json& v : j.at("visits")) {
    if (!v.is_array() || v.size() != 6) bad("visits", "an array of [dx, dy, dz (mm), rx, ry, rz (rad)]");
    std::array<double, 6> o{};
    for (std::size_t i = 0; i < 6; ++i) o[i] = number_of(v[i], "visits", -100, 100, "offsets in mm and rad");
    p.visits.push_back(o);
  }
  p.visit_cycles = integer("visit_cycles", 0, 1000, "a number of cycles in [0, 1000]");
  if (p.visit_cycles > 0 && p.visits.empty()) bad("visits", "visit poses when visit_cycles > 0");
  return p;
}

namespace {

// The centre pose: marker origin at centre_mm, z_M along the shaft
// (eq. 37's pitch and yaw), y_M towards the probe as far as the shaft
// allows, then the roll about z_M.
RigidTransform CentrePose(const RobotChainParams& p) {
  const Eigen::Vector3d z = ShaftDirection(p.pitch_rad, p.yaw_rad);
  const Eigen::Vector3d towards_probe(0, 0, -1);
  const Eigen::Vector3d y = (towards_probe - towards_probe.dot(z) * z).normalized();
  Eigen::Matrix3d R;
  R << y.cross(z), y, z;
  return {R * Eigen::AngleAxisd(p.roll_rad, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
          Eigen::Vector3d(p.centre_mm[0], p.centre_mm[1], p.centre_mm[2])};
}

// The centre pose moved by dp (im) and turned by rvec (its marker frame).
RigidTransform Offset(const RigidTransform& centre, const Eigen::Vector3d& dp, const Eigen::Vector3d& rvec) {
  return {centre.rotation() * RigidTransform::FromRotationVector(rvec, Eigen::Vector3d::Zero()).rotation(),
          centre.translation() + dp};
}

}  // namespace

std::vector<RobotChainPose> RobotChainPoses(const RobotChainParams& p) {
  const RigidTransform centre = CentrePose(p);
  std::vector<RobotChainPose> out;
  const auto add = [&](int visit, bool new_track, const RigidTransform& T) {
    const int k = static_cast<int>(out.size());
    out.push_back({k, visit, new_track, k / p.rate_hz, T});
  };
  // Lissajous offsets: components at 1, 2, 3 cycles over the trajectory
  // (translation and rotation interleaved), so no two move together.
  for (int k = 0; k < p.poses; ++k) {
    const double s = 2 * kPi * k / std::max(1, p.poses);
    const Eigen::Vector3d dp(p.translation_mm[0] * std::sin(s), p.translation_mm[1] * std::sin(2 * s + 1),
                             p.translation_mm[2] * std::sin(3 * s + 2));
    const Eigen::Vector3d dr(p.rotation_rad[0] * std::sin(2 * s), p.rotation_rad[1] * std::sin(3 * s + 0.5),
                             p.rotation_rad[2] * std::sin(s + 1.5));
    add(-1, k == 0, Offset(centre, dp, dr));
  }
  for (int c = 0; c < p.visit_cycles; ++c) {
    for (std::size_t v = 0; v < p.visits.size(); ++v) {
      const auto& o = p.visits[v];
      add(static_cast<int>(v), true, Offset(centre, {o[0], o[1], o[2]}, {o[3], o[4], o[5]}));
    }
  }
  return out;
}

// ---------------------------------------------------------------- the rig

namespace {

std::string ParameterNames() {
  std::string names;
  const json defaults = ToJson(RobotChainParams{});
  for (auto it = defaults.begin(); it != defaults.end(); ++it) names += (names.empty() ? "" : ", ") + it.key();
  return names;
}

// base's fields replaced by those of overrides (each must be a parameter).
RobotChainParams WithOverrides(const RobotChainParams& base, const json& overrides) {
  json j = ToJson(base);
  if (!overrides.is_object()) throw std::invalid_argument("robot-chain parameters: expected an object");
  for (auto it = overrides.begin(); it != overrides.end(); ++it) {
    if (!j.contains(it.key()))
      throw std::invalid_argument("unknown robot-chain parameter \"" + it.key() + "\" (" + ParameterNames() + ")");
    j[it.key()] = it.value();
  }
  return RobotChainParamsFromJson(j);
}

RobotChainParams ReadTrajectory(const std::optional<JsonNode>& n) {
  if (!n) return RobotChainParams{};
  n->RequireObject();
  try {
    return WithOverrides(RobotChainParams{}, n->value());
  } catch (const std::invalid_argument& e) {
    n->Fail(e.what());
  }
}

// The probe's grid cut to a box of roi voxels centred on centre (a
// scanner's zoom box): the apex, the field of view and the PSF stay the
// probe's.
void ReadVolumeSection(RobotChainRig& rig, const JsonNode& n, const fs::path& fixtures_root) {
  CheckMembers(n, {"probe", "depth_mm", "elevation_opening_deg", "elevation_aperture_mm", "elevation_near_fwhm_mm",
                   "roi_voxels", "roi_centre_mm", "instrument_seed", "scan_seed", "noise", "min_ridge_height_mm",
                   "surface_radius_mm"});
  std::string probe_id = "x4-volume";
  if (const auto v = n.Find("probe")) probe_id = v->NonEmptyString();
  const fs::path probe_file = fixtures_root / "transducers" / (probe_id + ".json");
  try {
    rig.probe = ReadVolumeProbeFile(probe_file.string());
  } catch (const std::exception& e) {
    n.At("probe").Fail("probe fixture \"" + probe_id + "\" not usable: " + e.what());
  }
  if (const auto v = n.Find("depth_mm")) rig.probe.depth_mm = v->NumberIn(10, 300, "an imaging depth in mm");
  // The fixture's opening angles and PSF are typical values (its notes); a
  // bench may state its own.
  if (const auto v = n.Find("elevation_opening_deg"))
    rig.probe.elevation_opening_deg = v->NumberIn(1, 170, "an angle in deg");
  if (const auto v = n.Find("elevation_aperture_mm"))
    rig.probe.elevation_aperture_mm = v->NumberIn(1, 100, "an aperture in mm");
  if (const auto v = n.Find("elevation_near_fwhm_mm"))
    rig.probe.elevation_near_fwhm_mm = v->NumberIn(0.05, 10, "a PSF width in mm");
  const JsonNode roi = n.At("roi_voxels");
  roi.ArraySize(3);
  for (std::size_t a = 0; a < 3; ++a) rig.probe.size[a] = roi.At(a).IntIn(8, 512, "a voxel count");
  const JsonNode centre = n.At("roi_centre_mm");
  centre.ArraySize(3);
  for (std::size_t a = 0; a < 3; ++a) {
    const double c = centre.At(a).NumberIn(-1e4, 1e4, "a position in mm (image frame)");
    rig.probe.origin_im[long(a)] = c - 0.5 * (rig.probe.size[a] - 1) * rig.probe.spacing[long(a)];
  }
  if (const auto v = n.Find("instrument_seed")) rig.instrument->seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto v = n.Find("scan_seed")) rig.scan.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto v = n.Find("noise")) rig.scan.noise = v->NumberIn(0, 1, "an electronic noise amplitude");
  if (const auto v = n.Find("min_ridge_height_mm"))
    rig.min_ridge_height_mm = v->NumberIn(0, 5, "a ridge height in mm");
  if (const auto v = n.Find("surface_radius_mm")) rig.surface_radius_mm = v->NumberIn(0, 50, "a radius in mm");
}

MarkerTwinConfig ReadMarkerTwin(const std::optional<JsonNode>& n) {
  MarkerTwinConfig c;
  c.acoustic_peak_mm = 0;  // the volumes make their own acoustic shift
  if (!n) return c;
  CheckMembers(*n, {"seed", "manufacturing_peak_mm"});
  if (const auto v = n->Find("seed")) c.seed = uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  if (const auto v = n->Find("manufacturing_peak_mm")) c.manufacturing_peak_mm = v->NumberIn(0, 5, "a peak error in mm");
  return c;
}

void ReadSection(RobotChainRig& rig, const JsonNode& root, const JsonNode& m, const fs::path& fixtures_root) {
  CheckMembers(m, {"robot", "shape", "twin", "T_base_image", "T_wrist_marker", "T_wrist_marker_nominal", "volume_twin",
                   "trajectory", "sim"});
  const JsonNode robot = m.At("robot");
  rig.robot = robot.NonEmptyString();
  if (!rig.bench.devices.robots.count(rig.robot))
    robot.Fail("\"" + rig.robot + "\" is not a robot of this bench's devices");
  if (!dynamic_cast<const SimRobot*>(rig.bench.devices.robots.at(rig.robot).get()))
    robot.Fail("\"" + rig.robot + "\" is not simulated: the robot-chain bench renders volumes with the volume twin, "
               "which needs the robot's true pose (no real 3-D ultrasound source is wired yet)");
  const JsonNode device = root.At("devices").At(rig.robot);
  if (const auto v = device.Find("repeatability")) rig.repeatability_mm = v->NonNegativeNumber();
  if (const auto v = device.Find("encoder_noise")) rig.encoder_noise_rad = v->NonNegativeNumber();

  const JsonNode shape = m.At("shape");
  rig.shape_id = shape.NonEmptyString();
  MarkerShape design = ReadBenchFixture(
      shape, fixtures_root, "markers", "marker shape", [](const fs::path& f) { return ReadMarkerShapeFile(f.string()); },
      &rig.shape_file);
  rig.twin = std::make_shared<const MarkerTwin>(std::move(design), ReadMarkerTwin(m.Find("twin")));
  rig.instrument.emplace(MarkedInstrument{rig.twin->TrueShape()});
  rig.T_base_image = ReadRotationVectorPose(m.At("T_base_image"));
  rig.T_wrist_marker = ReadRotationVectorPose(m.At("T_wrist_marker"));
  rig.T_wrist_marker_nominal = ReadRotationVectorPose(m.At("T_wrist_marker_nominal"));
  ReadVolumeSection(rig, m.At("volume_twin"), fixtures_root);
  rig.trajectory = ReadTrajectory(m.Find("trajectory"));
  if (const auto sim = m.Find("sim")) {
    CheckMembers(*sim, {"stop_answering_after"});
    if (const auto v = sim->Find("stop_answering_after"))
      rig.stop_answering_after = v->IntIn(0, 1 << 30, "a count of moves (0 = never)");
  }
}

}  // namespace

RobotChainRig LoadRobotChainRigJson(const json& j, const std::string& source, const fs::path& fixtures_root) {
  RobotChainRig rig;
  rig.bench = LoadBenchJson(j, source);
  ReadBenchSection(j, source, "robot_chain",
                   [&](const JsonNode& section) { ReadSection(rig, JsonNode(j, source), section, fixtures_root); });
  return rig;
}

RobotChainRig LoadRobotChainRig(const fs::path& bench_file, const fs::path& fixtures_root) {
  return LoadBenchRig(bench_file, [&](const json& j, const std::string& source) {
    return LoadRobotChainRigJson(j, source, fixtures_root);
  });
}

// ---------------------------------------------------------------- protocol

namespace {

// Where the wrist must go for the marker to be at T_image_marker, by the
// bench's T_base_image and the mount's nominal value (the plan; the
// true mount puts the marker a little elsewhere).
RigidTransform WristTarget(const RobotChainRig& rig, const RigidTransform& T_image_marker) {
  return rig.T_base_image * T_image_marker * rig.T_wrist_marker_nominal.inverse();
}

// The trajectory as the poses the chain evaluation will see, for the
// checks before anything moves.
void CheckPlan(const RobotChainRig& rig, const std::vector<RobotChainPose>& poses) {
  if (static_cast<int>(poses.size()) < chain::kMinChainSamples)
    throw ProtocolError("robot-chain: " + std::to_string(poses.size()) + " poses planned, at least " +
                        std::to_string(chain::kMinChainSamples) +
                        " are needed for the chain fit (raise trajectory.poses)");
  std::vector<chain::RobotChainSample> plan;
  for (const RobotChainPose& p : poses)
    plan.push_back({p.pose, p.time_s, WristTarget(rig, p.T_image_marker), p.T_image_marker, false, p.visit});
  try {
    chain::CheckRotationDiversity(plan);
  } catch (const chain::ChainInputError& e) {
    throw ProtocolError("robot-chain: the planned trajectory cannot determine the chain: " + std::string(e.what()) +
                        " (raise trajectory.rotation_rad)");
  }
}

}  // namespace

Protocol MakeRobotChainProtocol(const RobotChainParams& params, const RobotChainRig& rig) {
  RobotChainParamsFromJson(ToJson(params));  // the same checks as a file's
  const std::vector<RobotChainPose> poses = RobotChainPoses(params);
  CheckPlan(rig, poses);
  Protocol proto{kProtocolName, ToJson(params), {}};
  proto.steps.push_back({.kind = StepKind::home, .device = kRobotChainPoseAxis});
  for (const RobotChainPose& p : poses) {
    proto.steps.push_back({.kind = StepKind::checkpoint, .text = "pose " + std::to_string(p.pose)});
    proto.steps.push_back({.kind = StepKind::move, .device = kRobotChainPoseAxis, .target = double(p.pose)});
    proto.steps.push_back({.kind = StepKind::acquire, .device = kRobotChainSampler, .axis = kRobotChainPoseAxis,
                           .tags = {{"pose", p.pose}, {"visit", p.visit}}});
  }
  return proto;
}

namespace {

// The robot's trajectory as an axis for the runner: position = the pose
// number, a move = the robot's Cartesian move to that pose. So the runner's
// steps, checks, pause points and resume (which replays the last moves)
// apply to the robot unchanged. The robot comes up and goes down with it.
class RobotPoseAxis final : public Axis {
 public:
  RobotPoseAxis(RobotChainRig& rig, std::vector<RigidTransform> wrist_targets)
      : Axis(kRobotChainPoseAxis), rig_(rig), targets_(std::move(wrist_targets)) {
    limits_ = {0, double(targets_.size() - 1), 1e6, 1e9};
  }
  void home() override {
    require_active("home");
    state_ = AxisState::idle;
  }
  void move_absolute(double target, const MoveOptions&) override {
    require_active("move");
    if (state_ != AxisState::idle) fail("not homed");
    const long k = std::lround(target);
    if (k < 0 || k >= long(targets_.size())) fail("no pose " + std::to_string(k) + " in the trajectory");
    state_ = AxisState::moving;
    if (rig_.stop_answering_after > 0 && moves_++ >= rig_.stop_answering_after)
      throw DeviceError(rig_.robot, "stopped answering (simulated fault: after " +
                                        std::to_string(rig_.stop_answering_after) + " moves)");
    robot().move_cartesian(targets_[std::size_t(k)]);  // throws DeviceError naming the robot
    position_ = double(k);
    state_ = AxisState::idle;
  }
  void stop() override {}
  void reset_alarm() override {}
  double position() const override { return position_; }
  AxisState state() const override { return state_; }
  std::string alarm_reason() const override { return ""; }
  const AxisLimits& limits() const override { return limits_; }
  double resolution() const override { return 1; }
  double settle_time_s() const override { return 0; }

 protected:
  void on_activate() override {
    Robot& r = robot();
    if (r.lifecycle() == Lifecycle::unconfigured) r.configure();
    if (r.lifecycle() == Lifecycle::inactive) r.activate();
    state_ = AxisState::unhomed;
  }
  void on_deactivate() override {
    if (robot().lifecycle() == Lifecycle::active) robot().deactivate();
    state_ = AxisState::disabled;
  }

 private:
  Robot& robot() const { return *rig_.bench.devices.robots.at(rig_.robot); }

  RobotChainRig& rig_;
  std::vector<RigidTransform> targets_;
  AxisLimits limits_;
  int moves_ = 0;
  double position_ = 0;
  AxisState state_ = AxisState::disabled;
};

// A transform as the chain log's text carries it: translation and rotation
// vector, 17 digits, read back through FromRotationVector. The rotation is
// moved to a fixed point of that round trip (Log(Exp(r)) == r to the bit;
// one or two steps), so writing a sample read back from the file (a resumed
// run) reproduces its text exactly.
RigidTransform AsLogged(const RigidTransform& T) {
  Eigen::Vector3d r = T.rotation_vector();
  RigidTransform out = RigidTransform::FromRotationVector(r, T.translation());
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d next = out.rotation_vector();
    if (next == r) break;
    r = next;
    out = RigidTransform::FromRotationVector(r, T.translation());
  }
  return out;
}

std::string ExcludedKey(int pose) {
  char b[32];
  std::snprintf(b, sizeof b, "%s%03d", kExcludedPrefix, pose);
  return b;
}

// What a sample measured in this process leaves for the budget and the truth.
struct SampleRecord {
  int sample = 0, pose = 0;
  Joints q = Joints::Zero();
  MarkerLocation where;
  Eigen::VectorXd l;
  RigidTransform T_image_marker_true;
  RigidTransform T_image_marker;
  RigidTransform T_robot_wrist_true;
};

// The acquire steps' device: reads the encoders, renders the volume where
// the robot truly holds the marker, tracks it and appends the sample to the
// chain log (written atomically before the runner logs the step).
class RobotChainSampler final : public PositionReference {
 public:
  RobotChainSampler(RobotChainRig& rig, const Protocol& protocol, std::vector<RobotChainPose> poses,
                    MarkerTracker tracker,
                    chain::ChainLog header, fs::path chain_log_file, fs::path run_log,
                    std::function<void(const std::string&)> progress)
      : PositionReference(kRobotChainSampler),
        rig_(rig),
        protocol_(protocol),
        poses_(std::move(poses)),
        fresh_(tracker),
        tracker_(std::move(tracker)),
        log_(std::move(header)),
        file_(std::move(chain_log_file)),
        run_log_(std::move(run_log)),
        progress_(std::move(progress)),
        twin_(rig.probe, *rig.instrument, rig.scan) {}

  double measure(uint64_t step) override {
    require_active("track the marker");
    EnsureLoaded();
    const RobotChainPose& pose = PoseOfStep(step);
    auto& robot = dynamic_cast<SimRobot&>(*rig_.bench.devices.robots.at(rig_.robot));
    if (pose.new_track || pose.pose != last_pose_ + 1) tracker_ = fresh_;
    last_pose_ = pose.pose;

    const Joints q = robot.joint_positions();  // the encoders: one reading
    const RigidTransform T_robot_wrist = AsLogged(robot.forward_kinematics(q));
    const RigidTransform true_wrist = robot.true_T_base_wrist();
    const RigidTransform T_im_M_true = rig_.T_base_image.inverse() * true_wrist * rig_.T_wrist_marker;
    const SimulatedVolume v = twin_.Render(T_im_M_true, std::uint64_t(pose.pose));
    const std::string name = "pose " + std::to_string(pose.pose);
    const TrackedVolume r = tracker_.Track(v.volume, pose.time_s, name);
    const std::string head = name + "/" + std::to_string(poses_.size()) +
                             (pose.visit >= 0 ? " (visit " + std::to_string(pose.visit) + ")" : "") + ": ";
    const bool posed = r.measured && (r.status == TrackStatus::kOk || r.status == TrackStatus::kJump);
    if (!posed) {
      std::string why = std::string(ToString(r.status)) + (r.detail.empty() ? "" : ": " + r.detail);
      std::replace(why.begin(), why.end(), '\n', ' ');  // one header line of the chain log
      log_.conditions[ExcludedKey(pose.pose)] = why;
      Write();
      Say(head + "excluded, " + why);
      return 0;
    }
    const int index = static_cast<int>(log_.size());
    const RigidTransform T_image_marker = AsLogged(r.measured->T_im_M);
    log_.robot.push_back({index, pose.time_s, T_robot_wrist, T_image_marker, r.status == TrackStatus::kJump,
                          pose.visit});
    log_.time_s.push_back(pose.time_s);
    Write();
    records_.push_back({index, pose.pose, q, r.measured->where, r.measured->l, T_im_M_true, T_image_marker, true_wrist});
    Say(head + "sample " + std::to_string(index) + (r.status == TrackStatus::kJump ? " (jump flagged)" : "") +
        ", tracker error " + Fmt("%.3f", (T_image_marker.translation() - T_im_M_true.translation()).norm()) + " mm");
    return 1;
  }

  // A resumed run: the samples of chain-log.csv the run log records (a
  // pose measured by a process that died before logging it is redone).
  // Called once the runner has repaired the run log.
  void EnsureLoaded() {
    if (!loaded_) LoadEarlierSamples();
  }
  const chain::ChainLog& log() const { return log_; }
  const std::vector<SampleRecord>& records() const { return records_; }
  const MarkerTracker& tracker() const { return fresh_; }

 private:
  const RobotChainPose& PoseOfStep(uint64_t step) const {
    return poses_.at(protocol_.steps.at(step).tags.at("pose").get<std::size_t>());
  }

  void Say(const std::string& line) const {
    if (progress_) progress_(line);
  }

  void Write() {
    const WriteResult w = WriteFileAtomically(file_, chain::ChainLogCsv(log_), {.force = true});
    if (w.backup) fs::remove(*w.backup);  // rebuilt after every pose: no backups
  }

  void LoadEarlierSamples() {
    loaded_ = true;
    int logged = 0, next_pose = 0;
    for (const json& s : ReadSamples(run_log_)) {
      if (s.at("device") != kRobotChainSampler) continue;
      logged += s.at("measured").get<double>() > 0.5 ? 1 : 0;
      next_pose = std::max(next_pose, s.at("tags").at("pose").get<int>() + 1);
    }
    if (!fs::exists(file_)) {
      if (logged == 0) return;
      throw DeviceError(name(), file_.string() + " is missing, the run log records " + std::to_string(logged) +
                                    " samples: the run folder is incomplete; start a new run");
    }
    const chain::ChainLog earlier = chain::ReadChainLog(file_);
    if (static_cast<int>(earlier.size()) < logged)
      throw DeviceError(name(), file_.string() + " holds " + std::to_string(earlier.size()) + " samples, the run log " +
                                    std::to_string(logged) + ": the run folder is inconsistent; start a new run");
    for (int i = 0; i < logged; ++i) {
      log_.robot.push_back(earlier.robot[std::size_t(i)]);
      log_.time_s.push_back(earlier.time_s[std::size_t(i)]);
    }
    for (const auto& [key, value] : earlier.conditions.items()) {
      if (key.starts_with(kExcludedPrefix) && std::stoi(key.substr(std::string(kExcludedPrefix).size())) < next_pose)
        log_.conditions[key] = value;
    }
  }

  RobotChainRig& rig_;
  const Protocol& protocol_;
  std::vector<RobotChainPose> poses_;
  MarkerTracker fresh_;  // a tracker before its first volume: a new track
  MarkerTracker tracker_;
  chain::ChainLog log_;
  fs::path file_, run_log_;
  std::function<void(const std::string&)> progress_;
  VolumeTwin twin_;
  bool loaded_ = false;
  int last_pose_ = -2;
  std::vector<SampleRecord> records_;
};

MarkerTracker MakeTracker(const RobotChainRig& rig, const RobotChainParams& params, const fs::path& calibration) {
  MarkerTrackerOptions options;
  // The side the instrument comes from is known on the bench (the robot
  // holds it): it orients z_A when the shaft crosses the whole box.
  options.segmentation.tip_direction = CentrePose(params).rotation().col(2);
  options.detection.surface_radius_mm = rig.surface_radius_mm;
  options.detection.min_height_mm = rig.min_ridge_height_mm;
  options.shaft_radius_mm = rig.instrument->shaft_radius_mm;
  VolumeGeometry geometry{rig.probe.size, rig.probe.spacing, rig.probe.apex_im};
  if (calibration.empty()) return MarkerTracker(rig.twin->design(), geometry, options);
  return MarkerTracker(ShapeCalibrationFromDocument(ReadDocument(calibration), calibration.string()), geometry,
                       options);
}

// A chain log's frame name (letters, digits and _, starting with a letter)
// from a device or fixture id.
std::string FrameName(const std::string& id) {
  std::string name = "f_";
  for (char c : id) name += std::isalnum(static_cast<unsigned char>(c)) ? c : '_';
  return std::isalpha(static_cast<unsigned char>(id.empty() ? '0' : id[0])) ? name.substr(2) : name;
}

chain::ChainLog MakeHeader(const RobotChainRig& rig, const RobotChainParams& params, const fs::path& calibration) {
  chain::ChainLog log;
  log.source = "<live run>";
  log.protocol = chain::ChainProtocol::kRobotChain;
  log.frames = {{"robot", FrameName(rig.robot + "_base")},
                {"wrist", FrameName(rig.robot + "_flange")},
                {"image", FrameName(rig.probe.id)},
                {"marker", FrameName(rig.shape_id)}};
  log.T_wrist_marker_nominal = AsLogged(rig.T_wrist_marker_nominal);
  log.conditions["medium"] = "water tank (volume twin, clear water)";
  log.conditions["bench"] = rig.bench.name;
  log.conditions["probe"] = rig.probe.id + ", " + Fmt("%.0f", rig.probe.depth_mm) + " mm depth, box " +
                            std::to_string(rig.probe.size[0]) + " x " + std::to_string(rig.probe.size[1]) + " x " +
                            std::to_string(rig.probe.size[2]) + " voxels";
  log.conditions["marker_shape_calibration"] =
      calibration.empty() ? "none (the nominal shape " + rig.shape_id + ")" : calibration.string();
  log.conditions["trajectory"] = std::to_string(params.poses) + " poses at " + Fmt("%g", params.rate_hz) +
                                 " poses/s, " + std::to_string(params.visit_cycles) + " cycles of " +
                                 std::to_string(params.visits.size()) + " visit poses";
  log.conditions["tracker_pose"] = "the tracker's measurement per volume (jump: the innovation filter's flag)";
  return log;
}

// ---------------------------------------------------------------- budget and truth

// The chain position error predicted for the samples measured in this
// process (first order, sources independent, error_budget.h).
std::optional<chain::ErrorBudget> MakeBudget(const RobotChainRig& rig, const RobotChainSampler& sampler,
                                             const std::optional<chain::ChainEvaluation>& evaluation) {
  const std::vector<SampleRecord>& records = sampler.records();
  if (!evaluation || !evaluation->robot || records.size() < 2) return std::nullopt;
  const MarkerTracker& tracker = sampler.tracker();
  std::vector<chain::BudgetTerm> terms;

  // The marker-shape calibration: its document has no covariance, so its
  // residual statistics: method 1's per-ridge CV RMS at the calibration
  // location nearest the sample (by eq. 38's d_m), as the ridges' noise
  // left after correction, propagated through the corrected solve to t
  // (the marker's position along its shaft z_M).
  if (tracker.calibration()) {
    const ShapeCalibration& cal = *tracker.calibration();
    std::vector<Eigen::MatrixXd> per_sample;
    for (const SampleRecord& r : records) {
      const auto nearest = std::min_element(
          cal.corrections().begin(), cal.corrections().end(), [&](const LocationCorrection& a, const LocationCorrection& b) {
            return cal.Distance(a.where, r.where) < cal.Distance(b.where, r.where);
          });
      const double sigma = nearest->cv_rms;
      const chain::SampleModel model = [&](const Eigen::VectorXd& l) {
        return Eigen::VectorXd::Constant(1, tracker.Solve(l, r.where).t);
      };
      per_sample.push_back(chain::PropagateSource(model, r.l, sigma * sigma * Eigen::MatrixXd::Identity(r.l.size(),
                                                                                                      r.l.size())));
    }
    terms.push_back(chain::MakeBudgetTerm(
        "marker-shape calibration (residual statistics: per-ridge CV RMS of the nearest location, no covariance "
        "in the document), along the shaft",
        false, per_sample));
  }

  // The tracker across the shaft (the segmentation's axis), measured on the
  // twin: the covariance of the lateral (x_M, y_M) part of its true position
  // errors about their mean (a common offset is absorbed by T_im^R).
  {
    std::vector<Eigen::Vector2d> lateral;
    for (const SampleRecord& r : records) {
      const Eigen::Vector3d e = r.T_image_marker_true.rotation().transpose() *
                                (r.T_image_marker.translation() - r.T_image_marker_true.translation());
      lateral.push_back(e.head<2>());
    }
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& e : lateral) mean += e / double(lateral.size());
    Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
    for (const auto& e : lateral) cov += (e - mean) * (e - mean).transpose() / double(lateral.size() - 1);
    std::vector<Eigen::MatrixXd> per_sample(records.size(), Eigen::MatrixXd(cov));
    terms.push_back(chain::MakeBudgetTerm("tracker across the shaft (measured on the twin)", false, per_sample));
  }

  // The robot: its repeatability (the twin's model: a uniform ball of that
  // radius per move, per-axis variance r^2 / 5) and its encoder noise,
  // propagated through the kinematics to the marker origin (image frame).
  const Robot& robot = *rig.bench.devices.robots.at(rig.robot);
  const RigidTransform T_image_base = rig.T_base_image.inverse();
  std::vector<Eigen::MatrixXd> repeat, encoders;
  for (const SampleRecord& r : records) {
    repeat.push_back(Eigen::MatrixXd(Eigen::Matrix3d::Identity() * (rig.repeatability_mm * rig.repeatability_mm / 5)));
    if (rig.encoder_noise_rad > 0) {
      const chain::SampleModel model = [&](const Eigen::VectorXd& q) {
        return Eigen::VectorXd(T_image_base * robot.forward_kinematics(Joints(q)) * rig.T_wrist_marker.translation());
      };
      encoders.push_back(chain::PropagateSource(model, r.q, Eigen::MatrixXd::Identity(6, 6) *
                                                                 (rig.encoder_noise_rad * rig.encoder_noise_rad)));
    }
  }
  terms.push_back(chain::MakeBudgetTerm("robot repeatability (uniform ball of " + Fmt("%g", rig.repeatability_mm) +
                                            " mm)",
                                        false, repeat));
  if (!encoders.empty()) terms.push_back(chain::MakeBudgetTerm("robot encoder noise", false, encoders));
  const chain::RobotChainEvaluation& e = *evaluation->robot;
  return chain::MakeErrorBudget("chain position error (tracked minus robot marker origin, image frame; " +
                                    std::string(e.joint ? "joint AX=ZB" : "two-step") + " fit)",
                                std::move(terms), e.preferred_table().rms_position_error);
}

json PoseJson(const RigidTransform& T) {
  const Eigen::Vector3d t = T.translation(), r = T.rotation_vector();
  return {t.x(), t.y(), t.z(), r.x(), r.y(), r.z()};
}

json Truth(const RobotChainRig& rig, const RobotChainSampler& sampler) {
  json samples = json::array();
  for (const SampleRecord& r : sampler.records()) {
    const Eigen::Vector3d dp = r.T_image_marker.translation() - r.T_image_marker_true.translation();
    const Eigen::Vector3d dr =
        LogSO3(r.T_image_marker_true.rotation().transpose() * r.T_image_marker.rotation());
    const chain::RobotChainSample& s = sampler.log().robot.at(std::size_t(r.sample));
    samples.push_back({{"sample", r.sample},
                       {"pose", r.pose},
                       {"T_image_marker_true", PoseJson(r.T_image_marker_true)},
                       {"T_robot_wrist_true", PoseJson(r.T_robot_wrist_true)},
                       {"tracker_position_error_mm", {dp.x(), dp.y(), dp.z()}},
                       {"tracker_rotation_error_rad", {dr.x(), dr.y(), dr.z()}},
                       {"robot_position_error_mm",
                        (s.T_robot_wrist.translation() - r.T_robot_wrist_true.translation()).norm()}});
  }
  return {{"T_robot_image", PoseJson(rig.T_base_image)},
          {"T_wrist_marker", PoseJson(rig.T_wrist_marker)},
          {"samples", samples},
          {"note", "samples: those measured by this process (a resumed run's earlier ones are not here)"}};
}

}  // namespace

ChainRunResult RunRobotChainProtocol(const ChainRunRequest& request) {
  RobotChainRig rig = LoadRobotChainRig(request.bench_file, request.fixtures_root);
  const RobotChainParams params = [&] {
    try {
      return WithOverrides(rig.trajectory, request.parameters);
    } catch (const std::invalid_argument& e) {
      throw ProtocolError(std::string("robot-chain: ") + e.what());
    }
  }();
  const Protocol protocol = MakeRobotChainProtocol(params, rig);
  const fs::path run_log = RunLogIn(request.run_dir);
  const fs::path chain_file = request.run_dir / "chain-log.csv";
  CheckRunFolder(request.run_dir, request.resume);
  fs::create_directories(request.run_dir);

  const std::vector<RobotChainPose> poses = RobotChainPoses(params);
  std::vector<RigidTransform> targets;
  for (const RobotChainPose& p : poses) targets.push_back(WristTarget(rig, p.T_image_marker));
  DeviceSet& devices = rig.bench.devices;
  devices.axes[kRobotChainPoseAxis] = std::make_shared<RobotPoseAxis>(rig, targets);
  auto sampler = std::make_shared<RobotChainSampler>(rig, protocol, poses, MakeTracker(rig, params, request.calibrations.marker_shape),
                                                     MakeHeader(rig, params, request.calibrations.marker_shape),
                                                     chain_file, run_log, request.progress);

  if (request.progress) {
    request.progress("robot-chain on " + rig.bench.name + ": " + std::to_string(poses.size()) + " poses (" +
                     std::to_string(params.poses) + " trajectory, " + std::to_string(params.visit_cycles) +
                     " cycles of " + std::to_string(params.visits.size()) + " visits), marker shape " +
                     (request.calibrations.marker_shape.empty() ? rig.shape_id + " nominal (no calibration)"
                                                                : request.calibrations.marker_shape.string()));
  }
  RunInfo info;
  info.operator_name = request.operator_name;
  info.bench_file = request.bench_file;
  info.bench_sha256 = rig.bench.sha256;
  RunControl local;
  RunControl& control = request.control ? *request.control : local;
  ChainRunResult result;
  result.run = RunWithDevice(request.resume, protocol, devices, info, request.run_dir, control, sampler);
  result.chain_log_file = chain_file;
  if (request.resume) sampler->EnsureLoaded();
  if (!fs::exists(chain_file)) {
    // Nothing measured (a run that failed at once): an empty log still
    // states the header.
    const WriteResult w = WriteFileAtomically(chain_file, chain::ChainLogCsv(sampler->log()), {.force = true});
    if (w.backup) fs::remove(*w.backup);
  }
  // The file's numbers (17 digits of a rotation vector), not the matrices
  // they came from: the live figures are then exactly a recorded log's.
  result.log = chain::ReadChainLog(chain_file);
  std::optional<chain::ChainEvaluation> evaluation;
  try {
    evaluation = chain::EvaluateChainLog(result.log);
  } catch (const chain::ChainInputError& e) {
    if (request.progress) request.progress(std::string("no chain evaluation: ") + e.what());
  }
  result.budget = MakeBudget(rig, *sampler, evaluation);
  if (request.progress && result.budget) {
    request.progress("chain position error: measured RMS " + Fmt("%.3f", result.budget->measured_rms_mm) +
                     " mm over " + std::to_string(result.log.size()) + " samples, predicted " +
                     Fmt("%.3f", result.budget->predicted_rms_mm) + " mm");
  }
  result.truth = Truth(rig, *sampler);
  devices.axes.erase(kRobotChainPoseAxis);
  return result;
}

}  // namespace calbench::rigs
