#include "rigs/protocol/pivot_protocol.h"

#include <cmath>
#include <numbers>
#include <sstream>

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
}  // namespace

// ---------------------------------------------------------------- parameters

json ToJson(const PivotParams& p) {
  return {{"tilts_deg", p.tilts_deg},           {"azimuths", p.azimuths},
          {"azimuth_span_deg", p.azimuth_span_deg}, {"dwell_s", p.dwell_s},
          {"tip_wobble_mm", p.tip_wobble_mm},   {"wobble_seed", p.wobble_seed},
          {"sensor_noise", p.sensor_noise}};
}

PivotParams PivotParamsFromJson(const json& j) {
  const auto bad = [&](const char* key, const char* expected) {
    throw std::invalid_argument(std::string("pivot parameters: \"") + key + "\" " +
                                (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") + " (expected " +
                                expected + ")");
  };
  if (!j.is_object()) throw std::invalid_argument("pivot parameters: expected an object");
  const auto number = [&](const char* key, double lo, double hi, const char* expected) {
    if (!j.contains(key) || !j.at(key).is_number() || !(j.at(key).get<double>() >= lo) ||
        !(j.at(key).get<double>() <= hi))
      bad(key, expected);
    return j.at(key).get<double>();
  };
  PivotParams p;
  p.tilts_deg.clear();
  if (!j.contains("tilts_deg") || !j.at("tilts_deg").is_array() || j.at("tilts_deg").empty())
    bad("tilts_deg", "an array of tilt angles in deg");
  for (const json& t : j.at("tilts_deg")) {
    if (!t.is_number() || !(t.get<double>() >= 0) || !(t.get<double>() <= 80)) bad("tilts_deg", "tilts in [0, 80] deg");
    p.tilts_deg.push_back(t.get<double>());
  }
  if (!j.contains("azimuths") || !j.at("azimuths").is_number_integer() || j.at("azimuths").get<int>() < 1 ||
      j.at("azimuths").get<int>() > 1000)
    bad("azimuths", "a number of frames per tilt in [1, 1000]");
  p.azimuths = j.at("azimuths").get<int>();
  p.azimuth_span_deg = number("azimuth_span_deg", 0, 360, "an azimuth span in [0, 360] deg");
  p.dwell_s = number("dwell_s", 0, 60, "a settle time in [0, 60] s");
  p.tip_wobble_mm = number("tip_wobble_mm", 0, 5, "the tip's play (1 sigma) in [0, 5] mm");
  if (!j.contains("wobble_seed") || !j.at("wobble_seed").is_number_integer() || j.at("wobble_seed").get<long long>() < 0)
    bad("wobble_seed", "a seed >= 0");
  p.wobble_seed = j.at("wobble_seed").get<std::uint64_t>();
  if (!j.contains("sensor_noise") || !j.at("sensor_noise").is_boolean()) bad("sensor_noise", "true or false");
  p.sensor_noise = j.at("sensor_noise").get<bool>();
  return p;
}

namespace {

double AzimuthAt(const PivotParams& p, int j) {
  return p.azimuths > 1 ? j * p.azimuth_span_deg / (p.azimuths - 1) * kDeg : 0.0;
}

void CheckTarget(const std::string& name, const Axis& axis, double target, const std::string& what) {
  const AxisLimits& l = axis.limits();
  if (!(target >= l.soft_min && target <= l.soft_max)) {
    std::ostringstream m;
    m << "pivot parameters: " << what << " " << target / kDeg << " deg (" << target << " rad) is outside the soft limits ["
      << l.soft_min << ", " << l.soft_max << "] rad of " << name;
    throw std::invalid_argument(m.str());
  }
}

}  // namespace

Protocol MakePivotProtocol(const PivotParams& p, const std::string& tilt_axis, const Axis& tilt,
                           const std::string& azimuth_axis, const Axis& azimuth) {
  PivotParamsFromJson(ToJson(p));  // the same checks as a file's
  Protocol proto{"pivot", ToJson(p), {}};
  proto.steps.push_back({.kind = StepKind::home, .device = tilt_axis});
  proto.steps.push_back({.kind = StepKind::home, .device = azimuth_axis});
  int index = 0;
  for (const double t : p.tilts_deg) {
    CheckTarget(tilt_axis, tilt, t * kDeg, "tilt");
    proto.steps.push_back({.kind = StepKind::move, .device = tilt_axis, .target = t * kDeg});
    for (int j = 0; j < p.azimuths; ++j) {
      const double a = AzimuthAt(p, j);
      CheckTarget(azimuth_axis, azimuth, a, "azimuth");
      proto.steps.push_back({.kind = StepKind::checkpoint, .text = "frame " + std::to_string(index)});
      proto.steps.push_back({.kind = StepKind::move, .device = azimuth_axis, .target = a});
      proto.steps.push_back({.kind = StepKind::settle, .duration_s = p.dwell_s});
      proto.steps.push_back({.kind = StepKind::acquire, .device = kPivotFrameDevice, .axis = azimuth_axis,
                             .tags = {{"index", index}, {"tilt", t * kDeg}, {"azimuth", a}}});
      ++index;
    }
  }
  return proto;
}

namespace {

struct PivotRig {
  Bench bench;
  NeedleCameraBench camera;
  std::string tilt_axis, azimuth_axis;
  RigidTransform T_camera_pivot;  // truth
  double backdrop_distance_mm = 150, backdrop_albedo = 0.7;
  PivotParams params;

  // The stand's light backboard behind the needle, normal to the optical
  // axis (the banded needle needs a background its black bands stand out
  // from, as the grid's base gives).
  Scene Backdrop() const {
    Scene scene;
    ClutterPlane board;
    board.T_camera_plane = RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, backdrop_distance_mm));
    board.rect = {-300, -300, 300, 300};
    board.base_albedo = backdrop_albedo;
    scene.AddClutter(board);
    return scene;
  }

  // The needle's true direction from the axes' true carriage positions.
  Eigen::Vector3d TrueDirection() const {
    const double a = bench.carriages.at(azimuth_axis)->position(), t = bench.carriages.at(tilt_axis)->position();
    return T_camera_pivot.rotation() * (Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()) *
                                        Eigen::AngleAxisd(t, Eigen::Vector3d::UnitY()) * Eigen::Vector3d::UnitZ());
  }
};

PivotRig LoadPivotRig(const ChainRunRequest& request) {
  PivotRig rig;
  const json j = LoadNeedleBenchFile(request.bench_file, &rig.bench, &rig.camera);
  try {
    const JsonNode s = JsonNode(j, request.bench_file.string()).At("pivot");
    CheckMembers(s, {"azimuth_axis", "tilt_axis", "T_camera_pivot", "backdrop", "acquisition"});
    if (const auto b = s.Find("backdrop")) {
      CheckMembers(*b, {"distance_mm", "albedo"});
      if (const auto v = b->Find("distance_mm")) rig.backdrop_distance_mm = v->NumberIn(1, 1e4, "a distance in mm");
      if (const auto v = b->Find("albedo")) rig.backdrop_albedo = v->NumberIn(0.02, 0.98, "an albedo");
    }
    rig.azimuth_axis = ReadBenchAxis(rig.bench, s.At("azimuth_axis"), NeedleAxisKind::kRotary, true);
    rig.tilt_axis = ReadBenchAxis(rig.bench, s.At("tilt_axis"), NeedleAxisKind::kRotary, true);
    if (rig.azimuth_axis == rig.tilt_axis) s.At("tilt_axis").Fail("the tilt and azimuth axes must be two devices");
    rig.T_camera_pivot = ReadRotationVectorPose(s.At("T_camera_pivot"));
    rig.params = PivotParamsFromJson(
        MergeParameters(ToJson(PivotParams{}), s.Find("acquisition"), request.parameters, "pivot"));
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  } catch (const std::invalid_argument& e) {
    throw BenchError(request.bench_file.string() + ": " + e.what());
  }
  if (!rig.params.sensor_noise) rig.camera.render.read_noise_sigma = 0, rig.camera.render.electrons_per_grey = 0;
  return rig;
}

chain::ChainLog LogFromFrames(const PivotRig& rig, const json& frames) {
  chain::ChainLog log;
  log.source = "<live run>";
  log.protocol = chain::ChainProtocol::kPivot;
  log.frames = {{"tracker", "camera"}, {"needle", "needle"}};
  log.conditions = {{"bench", rig.bench.name}, {"camera", rig.camera.camera}, {"tracker", "needle tracker (rigs/tracking)"}};
  std::string skipped;
  for (const json& f : frames) {
    const json& t = f.at("tracked");
    if (!t.at("found").get<bool>()) {
      NoteSkipped(f, "frame " + std::to_string(f.at("index").get<int>()), &skipped);
      continue;
    }
    chain::PivotSample s;
    s.index = int(log.pivot.size());
    s.time_s = f.at("time_s");
    s.T_tracker_needle = NeedlePoseFromTip(Vec3Of(t.at("tip")), Vec3Of(t.at("direction")));
    log.pivot.push_back(s);
    log.time_s.push_back(s.time_s);
  }
  if (!skipped.empty()) log.conditions["skipped"] = skipped;
  return log;
}

class PivotFrameDevice final : public NeedleFrameDevice {
 public:
  PivotFrameDevice(PivotRig& rig, const Protocol& protocol, const NeedleCameraTracker& tracker,
                   const ChainRunRequest& request)
      : NeedleFrameDevice(kPivotFrameDevice, "grab a camera frame", protocol, rig.camera, tracker, request,
                          rig.bench.devices.clock),
        rig_(rig) {}

 private:
  Measured Record(uint64_t k, const json& tags, json* record) override {
    const PivotParams& p = rig_.params;
    const Eigen::Vector3d wobble(HashGaussian(p.wobble_seed, 1, k), HashGaussian(p.wobble_seed, 2, k),
                                 HashGaussian(p.wobble_seed, 3, k));
    const Eigen::Vector3d tip = rig_.T_camera_pivot.translation() + p.tip_wobble_mm * wobble;
    const Eigen::Vector3d direction = rig_.TrueDirection();
    const NeedleBenchCamera::Shot shot = twin_.Render(rig_.Backdrop(), rig_.camera.NeedleAt(tip, direction), k);
    const int index = tags.at("index");
    const track_needle::FrameResult tracked =
        tracker_.Track("frame " + std::to_string(index) + " (step " + std::to_string(k) + ")", shot.image);
    (*record)["index"] = index;
    (*record)["tracked"] = TrackedJson(tracked);
    (*record)["truth"] = {{"tip", Vec3Json(tip)}, {"direction", Vec3Json(direction)}};
    std::ostringstream line;
    line << "sample " << index + 1 << "/" << p.tilts_deg.size() * std::size_t(p.azimuths) << ": tilt "
         << tags.at("tilt").get<double>() / kDeg << " deg, azimuth " << tags.at("azimuth").get<double>() / kDeg
         << " deg: " << DescribeTracked(tracked);
    return {tracked.found ? 1.0 : 0.0, line.str()};
  }

  chain::ChainLog ChainLogOf(const json& frames) const override { return LogFromFrames(rig_, frames); }

  PivotRig& rig_;
};

// ---------------------------------------------------------------- budget

// The pivot fit's residual vectors R_i tip + t_i - pivot, stacked.
Eigen::VectorXd PivotResiduals(const std::vector<NeedleCameraTracker::Tip>& tips) {
  std::vector<RigidTransform> poses;
  for (const auto& t : tips) poses.push_back(NeedlePoseFromTip(t.tip, t.direction));
  Eigen::VectorXd r(3 * long(poses.size()));
  try {
    const chain::PivotResult fit = chain::EvaluatePivot(poses);
    for (std::size_t i = 0; i < poses.size(); ++i)
      r.segment<3>(3 * long(i)) = poses[i] * fit.tip_in_tool - fit.pivot_in_tracker;
  } catch (const chain::ChainInputError&) {
    r.setConstant(std::nan(""));
  }
  return r;
}

// Each source's covariance of the RESIDUALS (what the pivot RMS measures:
// the fit absorbs what is common to every frame), first order.
chain::ErrorBudget PivotBudget(const NeedleCameraTracker& tracker, const PivotParams& params, const json& frames,
                               double measured_rms) {
  const LensModel& lens = tracker.calibration().lens;
  std::vector<std::vector<Eigen::Vector2d>> points;
  for (const json& f : frames)
    if (f.at("tracked").at("found").get<bool>()) points.push_back(EdgePointsOf(f));
  const std::size_t n = points.size();
  const auto tips_of = [&](const LensModel& l, const std::vector<std::vector<Eigen::Vector2d>>& q) {
    std::vector<NeedleCameraTracker::Tip> tips;
    for (const auto& frame : q) {
      const auto t = tracker.TipFrom(l, frame);
      tips.push_back(t.value_or(NeedleCameraTracker::Tip{Eigen::Vector3d::Constant(std::nan("")), Eigen::Vector3d::UnitZ()}));
    }
    return tips;
  };
  const auto blocks = [&](const Eigen::MatrixXd& cov) {
    std::vector<Eigen::MatrixXd> out;
    for (std::size_t i = 0; i < n; ++i) out.push_back(cov.block<3, 3>(3 * long(i), 3 * long(i)));
    return out;
  };
  // Edge points of every frame, flattened.
  Eigen::VectorXd q0;
  {
    std::vector<double> v;
    for (const auto& frame : points)
      for (const Eigen::Vector2d& q : frame) v.insert(v.end(), {q.x(), q.y()});
    q0 = Eigen::Map<Eigen::VectorXd>(v.data(), long(v.size()));
  }
  const auto unflatten = [&](const Eigen::VectorXd& v) {
    std::vector<std::vector<Eigen::Vector2d>> q = points;
    long k = 0;
    for (auto& frame : q)
      for (Eigen::Vector2d& p : frame) p = v.segment<2>(k), k += 2;
    return q;
  };
  std::vector<chain::BudgetTerm> terms;
  if (const auto& cov = tracker.intrinsics_covariance()) {
    const Eigen::VectorXd theta = Eigen::Map<const Eigen::VectorXd>(lens.intrinsics().data(), long(lens.intrinsics().size()));
    const Eigen::MatrixXd c = chain::PropagateSource(
        [&](const Eigen::VectorXd& t) -> Eigen::VectorXd {
          const LensModel l(lens.name(), std::vector<double>(t.data(), t.data() + t.size()), lens.imager());
          return PivotResiduals(tips_of(l, points));
        },
        theta, *cov);
    terms.push_back(chain::MakeBudgetTerm("camera intrinsics", true, blocks(c)));
  }
  const double se = tracker.settings().edge_sigma_px;
  const Eigen::MatrixXd edges = chain::PropagateSource(
      [&](const Eigen::VectorXd& v) -> Eigen::VectorXd { return PivotResiduals(tips_of(lens, unflatten(v))); }, q0,
      Eigen::MatrixXd::Identity(q0.size(), q0.size()) * se * se);
  terms.push_back(chain::MakeBudgetTerm("edge-point noise", false, blocks(edges)));
  // The tip's play in the divot moves the tracked tip with the true one.
  const std::vector<NeedleCameraTracker::Tip> tips = tips_of(lens, points);
  Eigen::VectorXd w0(3 * long(n));
  for (std::size_t i = 0; i < n; ++i) w0.segment<3>(3 * long(i)) = tips[i].tip;
  const double sw = params.tip_wobble_mm;
  const Eigen::MatrixXd wobble = chain::PropagateSource(
      [&](const Eigen::VectorXd& w) -> Eigen::VectorXd {
        std::vector<NeedleCameraTracker::Tip> moved = tips;
        for (std::size_t i = 0; i < n; ++i) moved[i].tip = w.segment<3>(3 * long(i));
        return PivotResiduals(moved);
      },
      w0, Eigen::MatrixXd::Identity(w0.size(), w0.size()) * sw * sw);
  terms.push_back(chain::MakeBudgetTerm("placement error (tip play in the divot)", false, blocks(wobble)));
  return chain::MakeErrorBudget("pivot residual |R_i tip + t_i - pivot| (pose method), camera frame",
                                std::move(terms), measured_rms);
}

json PivotTruth(const PivotRig& rig, const json& frames) {
  json samples = json::array();
  double ss = 0;
  int n = 0;
  std::vector<Eigen::Vector3d> errors;
  for (const json& f : frames) {
    if (!f.at("tracked").at("found").get<bool>()) continue;
    const Eigen::Vector3d tip = Vec3Of(f.at("tracked").at("tip")), true_tip = Vec3Of(f.at("truth").at("tip"));
    samples.push_back({{"sample", n},
                       {"true_tip", Vec3Json(true_tip)},
                       {"true_direction", f.at("truth").at("direction")},
                       {"tip_error_mm", Vec3Json(tip - true_tip)}});
    ss += (tip - true_tip).squaredNorm();
    errors.push_back(tip - true_tip);
    ++n;
  }
  // What a pivot test can see of the tracker's error: its scatter from
  // frame to frame (the part common to every frame, e.g. a calibration's
  // bias, moves the pivot, not the residuals).
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& e : errors) mean += e / double(errors.size());
  double scatter = 0;
  for (const Eigen::Vector3d& e : errors) scatter += (e - mean).squaredNorm();
  return {{"pivot", Vec3Json(rig.T_camera_pivot.translation())},
          {"samples", samples},
          {"tip_error_rms_mm", n ? std::sqrt(ss / n) : 0.0},
          {"tip_error_scatter_rms_mm", n ? std::sqrt(scatter / n) : 0.0}};
}

}  // namespace

ChainRunResult RunPivotProtocol(const ChainRunRequest& request) {
  PivotRig rig = LoadPivotRig(request);
  const NeedleCameraTracker tracker(request.calibrations, rig.camera.tracker);
  Protocol protocol;
  try {
    protocol = MakePivotProtocol(rig.params, rig.tilt_axis, rig.bench.devices.axis(rig.tilt_axis), rig.azimuth_axis,
                                 rig.bench.devices.axis(rig.azimuth_axis));
  } catch (const std::invalid_argument& e) {
    throw ProtocolError(e.what());
  }
  auto device = std::make_shared<PivotFrameDevice>(rig, protocol, tracker, request);
  ChainRunResult result;
  result.run = RunNeedleProtocol(request, rig.bench, protocol, device);
  result.chain_log_file = NeedleChainLogFile(request.run_dir);
  const json frames = ReadNeedleFrames(request.run_dir);
  result.truth = PivotTruth(rig, frames);
  result.log = WriteNeedleRunFiles(request.run_dir, LogFromFrames(rig, frames), frames, "<live run>");
  if (result.log.pivot.size() < std::size_t(chain::kMinPivotPoses)) return result;
  try {
    const chain::ChainEvaluation evaluation = chain::EvaluateChainLog(result.log);
    result.budget = PivotBudget(tracker, rig.params, frames, evaluation.pivot->rms);
  } catch (const chain::ChainInputError&) {
    // No figures to budget (e.g. too little tilt): the evaluation of the
    // log names the reason; the run and its files stand.
  }
  return result;
}

}  // namespace calbench::rigs
