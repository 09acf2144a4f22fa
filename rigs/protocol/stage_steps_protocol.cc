#include "rigs/protocol/stage_steps_protocol.h"

#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>
#include <stdexcept>

#include "libcal/camera/opencv_api.h"
#include "libcal/chain/evaluation.h"
#include "libcal/io/calibration_document.h"
#include "libcal/io/document_error.h"
#include "libcal/io/sha256.h"
#include "libcal/ultrasound/point_segmentation.h"
#include "rigs/protocol/bench.h"
#include "rigs/protocol/needle_bench.h"
#include "rigs/protocol/wedge_protocol.h"

namespace calbench::rigs {

namespace fs = std::filesystem;
using nlohmann::json;

json ToJson(const StageStepsParams& p) {
  return {{"lateral_positions", p.lateral_positions}, {"lateral_step_mm", p.lateral_step_mm},
          {"lateral_first", p.lateral_first},         {"depths", p.depths},
          {"speed", p.speed},                         {"dwell_s", p.dwell_s}};
}

StageStepsParams StageStepsParamsFromJson(const json& j) {
  const auto bad = [&](const char* key, const char* expected) {
    throw std::invalid_argument(std::string("stage-steps parameters: \"") + key + "\" " +
                                (j.contains(key) ? "is " + DescribeValue(j.at(key)) : "missing") + " (expected " +
                                expected + ")");
  };
  if (!j.is_object()) throw std::invalid_argument("stage-steps parameters: expected an object");
  for (const auto& [key, value] : j.items())
    if (!ToJson(StageStepsParams{}).contains(key))
      throw std::invalid_argument("stage-steps parameters: unknown parameter \"" + key +
                                  "\" (lateral_positions, lateral_step_mm, lateral_first, depths, speed, dwell_s)");
  StageStepsParams p;
  if (!j.contains("lateral_positions") || !j.at("lateral_positions").is_number_integer() ||
      j.at("lateral_positions") < 1 || j.at("lateral_positions") > 1000)
    bad("lateral_positions", "an integer in [1, 1000]");
  p.lateral_positions = j.at("lateral_positions").get<int>();
  const auto number = [&](const char* key, bool nonnegative) {
    if (!j.contains(key) || !j.at(key).is_number() || (nonnegative && j.at(key).get<double>() < 0))
      bad(key, nonnegative ? "a number >= 0" : "a number");
    return j.at(key).get<double>();
  };
  p.lateral_step_mm = number("lateral_step_mm", false);
  p.lateral_first = number("lateral_first", false);
  p.speed = number("speed", true);
  p.dwell_s = number("dwell_s", true);
  if (!j.contains("depths") || !j.at("depths").is_array() || j.at("depths").empty()) bad("depths", "a non-empty array");
  p.depths.clear();
  for (const json& d : j.at("depths")) {
    if (!d.is_number()) bad("depths", "numbers (depth stage positions, mm)");
    p.depths.push_back(d.get<double>());
  }
  if (p.lateral_positions > 1 && p.lateral_step_mm == 0) bad("lateral_step_mm", "a non-zero step");
  return p;
}

namespace {

constexpr const char* kProtocolName = "stage-steps";
constexpr const char* kSampleDevice = "stage_steps_sample";

// ---------------------------------------------------------------- the bench

struct StageStepsSetup {
  std::string lateral_stage, depth_stage;
  double lateral_reference = 0, depth_reference = 0;
  Eigen::Vector3d lateral_direction = Eigen::Vector3d::UnitX(), depth_direction = Eigen::Vector3d::UnitY();
  Eigen::Vector3d tip = Eigen::Vector3d::Zero(), direction = Eigen::Vector3d::UnitZ();  // transducer frame, truth
  NeedleTarget echo;  // reflection, density, seed (pose per sample)
  std::shared_ptr<BModeTwin> twin;
  PointSegmentationOptions segmentation;
  Eigen::Vector2d segmentation_sigma_mm = Eigen::Vector2d::Zero();
  std::set<int> echo_missing_at, camera_blocked_at;
};

Eigen::Vector3d ReadVector(const JsonNode& n, bool unit) {
  n.ArraySize(3);
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i) v[long(i)] = n.At(i).NumberIn(-1e4, 1e4, "a coordinate (mm)");
  if (unit) {
    if (v.norm() < 1e-6) n.Fail("a direction must not be zero");
    v.normalize();
  }
  return v;
}

std::set<int> ReadIndices(const std::optional<JsonNode>& n) {
  std::set<int> out;
  if (!n) return out;
  for (std::size_t i = 0; i < n->ArraySize(); ++i) out.insert(n->At(i).IntIn(0, 1 << 20, "a sample index"));
  return out;
}

StageStepsSetup ReadSetup(const JsonNode& s, const Bench& bench) {
  CheckMembers(s, {"lateral_stage", "depth_stage", "reference_positions", "lateral_direction", "depth_direction",
                     "needle", "probe", "scanner", "medium", "segmentation", "acquisition", "sim"});
  StageStepsSetup r;
  r.lateral_stage = ReadBenchAxis(bench, s.At("lateral_stage"), NeedleAxisKind::kLinear, true);
  r.depth_stage = ReadBenchAxis(bench, s.At("depth_stage"), NeedleAxisKind::kLinear, true);
  if (r.lateral_stage == r.depth_stage) s.At("depth_stage").Fail("the depth stage must be another axis than the lateral one");
  const JsonNode ref = s.At("reference_positions");
  CheckMembers(ref, {"lateral", "depth"});
  r.lateral_reference = ref.At("lateral").NumberIn(-1e4, 1e4, "a stage position (mm)");
  r.depth_reference = ref.At("depth").NumberIn(-1e4, 1e4, "a stage position (mm)");
  r.lateral_direction = ReadVector(s.At("lateral_direction"), true);
  r.depth_direction = ReadVector(s.At("depth_direction"), true);
  const JsonNode needle = s.At("needle");
  CheckMembers(needle, {"tip", "direction", "echo"});
  r.tip = ReadVector(needle.At("tip"), false);
  r.direction = ReadVector(needle.At("direction"), true);
  if (const auto echo = needle.Find("echo")) {
    CheckMembers(*echo, {"reflection", "reflectors_per_mm", "seed"});
    if (const auto v = echo->Find("reflection")) r.echo.reflection = v->NumberIn(0, 10, "an echo amplitude");
    if (const auto v = echo->Find("reflectors_per_mm")) r.echo.reflectors_per_mm = v->NumberIn(1, 1000, "reflectors per mm");
    if (const auto v = echo->Find("seed")) r.echo.seed = std::uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  }
  r.twin = ReadBModeTwinSection(s);
  if (const auto seg = s.Find("segmentation")) {
    CheckMembers(*seg, {"smoothing_mm", "min_contrast_grey", "sigma_mm"});
    if (const auto v = seg->Find("smoothing_mm")) r.segmentation.smoothing_mm = v->NumberIn(0, 5, "a smoothing in mm");
    if (const auto v = seg->Find("min_contrast_grey"))
      r.segmentation.min_contrast_grey = v->NumberIn(1, 254, "a contrast in grey levels");
    const JsonNode sigma = seg->At("sigma_mm");
    sigma.ArraySize(2);
    for (std::size_t i = 0; i < 2; ++i)
      r.segmentation_sigma_mm[long(i)] = sigma.At(i).NumberIn(0, 10, "a segmentation noise (mm, 1 sigma)");
  } else {
    s.At("segmentation");  // fails: the budget needs the segmentation noise
  }
  if (const auto sim = s.Find("sim")) {
    CheckMembers(*sim, {"echo_missing_at", "camera_blocked_at"});
    r.echo_missing_at = ReadIndices(sim->Find("echo_missing_at"));
    r.camera_blocked_at = ReadIndices(sim->Find("camera_blocked_at"));
  }
  return r;
}

// The parameters: the defaults, the bench's acquisition, the request's
// overrides, in that order.
StageStepsParams Parameters(const json& root, const json& overrides, const std::string& source) {
  try {
    return StageStepsParamsFromJson(MergeParameters(ToJson(StageStepsParams{}),
                                                    JsonNode(root, source).At("stage_steps").Find("acquisition"),
                                                    overrides, "stage-steps"));
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  } catch (const std::invalid_argument& e) {
    throw BenchError(source + ": " + e.what());
  }
}

Protocol MakeStageStepsProtocol(const StageStepsParams& p, const StageStepsSetup& s) {
  Protocol proto{kProtocolName, ToJson(p), {}};
  proto.steps.push_back({.kind = StepKind::home, .device = s.lateral_stage});
  proto.steps.push_back({.kind = StepKind::home, .device = s.depth_stage});
  int index = 0;
  for (std::size_t series = 0; series < p.depths.size(); ++series) {
    proto.steps.push_back({.kind = StepKind::move, .device = s.depth_stage, .target = p.depths[series], .speed = p.speed});
    for (int i = 0; i < p.lateral_positions; ++i, ++index) {
      const double x = p.lateral_first + i * p.lateral_step_mm;
      proto.steps.push_back({.kind = StepKind::move, .device = s.lateral_stage, .target = x, .speed = p.speed});
      proto.steps.push_back({.kind = StepKind::settle, .duration_s = p.dwell_s});
      proto.steps.push_back({.kind = StepKind::acquire, .device = kSampleDevice, .axis = s.lateral_stage,
                             .tags = {{"index", index}, {"series", series}, {"lateral", x}, {"depth", p.depths[series]}}});
      proto.steps.push_back({.kind = StepKind::checkpoint, .text = "sample " + std::to_string(index)});
    }
  }
  return proto;  // StartRun checks it against the devices (soft limits, speeds) before anything moves
}

// ---------------------------------------------------------------- the calibrations' covariances

struct DocumentCovariances {
  std::optional<TransformCovariance> camera_to_transducer;
  std::optional<TransformCovariance> image_to_transducer;
  Eigen::Vector2d spacing_sigma_mm = Eigen::Vector2d::Zero();
};

std::optional<TransformCovariance> TransformCovarianceIn(const fs::path& file, const std::string& from) {
  const CalibrationDocument doc = ReadDocument(file);
  for (const NamedTransform& t : doc.transforms)
    if (t.to == "transducer" && t.from == from) return t.covariance;
  return std::nullopt;
}

DocumentCovariances ReadCovariances(const ChainCalibrations& c) {
  DocumentCovariances d;
  d.camera_to_transducer = TransformCovarianceIn(c.camera_to_transducer, "camera");
  d.image_to_transducer = TransformCovarianceIn(c.image_to_transducer, "image");
  const CalibrationDocument doc = ReadDocument(c.image_to_transducer);
  const json sigma = doc.results.value("pixel_spacing_sigma_mm", json::object());
  if (sigma.contains("u") && sigma["u"].is_number()) d.spacing_sigma_mm.x() = sigma["u"].get<double>();
  if (sigma.contains("v") && sigma["v"].is_number()) d.spacing_sigma_mm.y() = sigma["v"].get<double>();
  return d;
}

// ---------------------------------------------------------------- run folder

std::string Figure(double v) {
  std::ostringstream s;
  s.precision(3);
  s << v;
  return s.str();
}

std::string Stem(const char* kind, int index) {
  char b[48];
  std::snprintf(b, sizeof b, "%s-%03d", kind, index);
  return b;
}

json Vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (int i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

Eigen::VectorXd VecOf(const json& a) {
  Eigen::VectorXd v(long(a.size()));
  for (std::size_t i = 0; i < a.size(); ++i) v[long(i)] = a[i].get<double>();
  return v;
}

chain::ChainLog EmptyLog(const StageStepsSetup& s) {
  chain::ChainLog log;
  log.source = "<live run>";
  log.protocol = chain::ChainProtocol::kStageSteps;
  log.frames = {{"image", "us_image"}};
  log.conditions = {{"medium", "water bath, " + std::to_string(int(std::lround(s.twin->medium().speed_of_sound))) +
                                   " m/s"},
                    {"test", "needle stepped laterally through the image plane on a linear stage"}};
  return log;
}

// The chain log of the complete samples among `frames`, numbered in order.
chain::ChainLog LogOf(const StageStepsSetup& s, const json& frames) {
  chain::ChainLog log = EmptyLog(s);
  for (const json& f : frames) {
    if (f.at("status") != "complete") continue;
    chain::StageStepSample x;
    x.index = int(log.stage.size());
    x.stage_mm = f.at("lateral_commanded").get<double>();
    x.needle_point = VecOf(f.at("tracked").at("needle_point"));
    x.needle_direction = VecOf(f.at("tracked").at("needle_direction"));
    x.segmented = VecOf(f.at("segmented").at("image_mm"));
    log.stage.push_back(x);
    log.time_s.push_back(f.at("time_s").get<double>());
  }
  return log;
}

// ---------------------------------------------------------------- one sample

struct Rig {
  Bench bench;
  NeedleCameraBench camera_bench;
  StageStepsSetup setup;
  Phantom bath;  // no faces: water
};

class StageStepsDevice final : public NeedleFrameDevice {
 public:
  StageStepsDevice(Rig& rig, const Protocol& protocol, const NeedleCameraTracker& tracker,
                   const ChainRunRequest& request, int total)
      : NeedleFrameDevice(kSampleDevice, "acquire a stage-steps sample", protocol, rig.camera_bench, tracker, request,
                          rig.bench.devices.clock),
        rig_(rig),
        total_(total) {}

 private:
  chain::ChainLog ChainLogOf(const json& frames) const override { return LogOf(rig_.setup, frames); }

  Measured Record(uint64_t k, const json& tags, json* record) override {
    const int index = tags.at("index").get<int>();
    const StageStepsSetup& s = rig_.setup;
    const double lateral = rig_.bench.carriages.at(s.lateral_stage)->position();
    const double depth = rig_.bench.carriages.at(s.depth_stage)->position();
    const Eigen::Vector3d tip = s.tip + (lateral - s.lateral_reference) * s.lateral_direction +
                                (depth - s.depth_reference) * s.depth_direction;
    NeedleTarget needle = s.echo;
    needle.radius_mm = rig_.camera_bench.needle.radius_mm();  // the needle the camera sees
    needle.point = tip;
    needle.direction = s.direction;

    // The camera.
    const RigidTransform T_camera_transducer = rig_.camera_bench.T_transducer_camera.inverse();
    std::optional<Needle> seen;
    if (!s.camera_blocked_at.contains(index))
      seen = rig_.camera_bench.NeedleAt(T_camera_transducer * tip, T_camera_transducer.rotation() * s.direction);
    const NeedleBenchCamera::Shot shot = twin_.Render(Scene{}, seen, k);
    const std::string camera_file = "frames/" + Stem("camera", index) + ".png";
    WritePng(camera_file, shot.image);
    track_needle::CheckImageSize(tracker_.calibration(), shot.image.width, shot.image.height, camera_file);
    const NeedleExtraction extraction = ExtractNeedleFeatures(shot.image, tracker_.settings().extraction);
    const track_needle::FrameResult tracked =
        track_needle::TrackExtraction(camera_file, extraction, tracker_.calibration(), tracker_.settings().track);

    // The ultrasound.
    std::vector<NeedleTarget> in_water;
    if (!s.echo_missing_at.contains(index)) in_water.push_back(needle);
    const BModeFrame frame = s.twin->Render(rig_.bath, RigidTransform(), k, in_water);
    const std::string bmode_file = "frames/" + Stem("bmode", index) + ".png";
    WritePng(bmode_file, frame.image);
    const track_needle::UltrasoundImageCalibration& us = *tracker_.calibration().ultrasound;
    const PointSegmentation seg =
        SegmentNeedlePoint(frame.image, Eigen::Vector2d(us.spacing_u_mm, us.spacing_v_mm), s.segmentation);

    json& r = *record;
    r["index"] = index;
    r["series"] = tags.at("series");
    r["lateral_commanded"] = rig_.bench.devices.axis(s.lateral_stage).position();
    r["depth_commanded"] = rig_.bench.devices.axis(s.depth_stage).position();
    r["camera_image"] = camera_file;
    r["bmode_image"] = bmode_file;
    std::string reason;
    json t = {{"found", tracked.found}};
    if (!tracked.found) {
      reason = "camera: " + tracked.reason;
      t["reason"] = tracked.reason;
    } else {
      json points = json::array();
      for (const Eigen::Vector2d& q : tracked.edge_points_px) points.push_back({q.x(), q.y()});
      t["edge_points_px"] = points;
      t["reprojection_rms_px"] = tracked.pose.reprojection_rms_px;
      t["needle_point"] = Vec(tracked.image->point);
      t["needle_direction"] = Vec(tracked.image->direction);
      // The needle bench's guards (Track's, which this bypasses only for its
      // tip check: the tip is under water here and not needed): fewer than
      // extraction.min_edge_points is no needle already; a pose that
      // reprojects its edges worse than max_reprojection_px rests on a missed
      // or false edge (a 3-point pose fits any 3 exactly: hence 4 here).
      const double max_rms = tracker_.settings().max_reprojection_px;
      if (tracked.pose.reprojection_rms_px > max_rms)
        reason = "camera: the marking edges do not fit the needle's spacings (reprojection RMS " +
                 Figure(tracked.pose.reprojection_rms_px) + " px, max " + Figure(max_rms) +
                 " px): an edge missed or a false one";
      else if (std::abs(tracked.image->direction.normalized().z()) < std::sin(2 * M_PI / 180))
        reason = "camera: the tracked needle is parallel to the image plane (within 2 deg): no intersection";
      if (tracked.intersection_mm) t["intersection_mm"] = Vec(tracked.intersection_mm->head<2>());
    }
    json g = {{"found", seg.found}};
    if (!seg.found) {
      if (reason.empty()) reason = "ultrasound: " + seg.reason;
      g["reason"] = seg.reason;
    } else {
      g["pixel"] = Vec(seg.pixel);
      g["image_mm"] = Vec(seg.image_mm);
      g["peak_grey"] = seg.peak_grey;
      g["background_grey"] = seg.background_grey;
      g["blob_area_mm2"] = seg.blob_area_mm2;
    }
    r["tracked"] = t;
    r["segmented"] = g;
    r["status"] = reason.empty() ? "complete" : "refused";
    double error = -1;
    if (reason.empty()) {
      error = (VecOf(t.at("intersection_mm")) - seg.image_mm).norm();
      r["error_mm"] = error;
    } else {
      r["reason"] = reason;
    }
    r["truth"] = Truth(needle, frame, t, g, lateral, depth);
    r["truth"]["edge_point_errors_px"] = EdgePointErrors(tracked, shot.needle);
    std::ostringstream line;
    line.precision(3);
    line << "sample " << index + 1 << "/" << total_ << ": ";
    if (reason.empty())
      line << "error " << error << " mm";
    else
      line << "REFUSED: " << reason;
    return {error, line.str()};
  }

  void WritePng(const std::string& relative, const ImageU8& image) const {
    const fs::path path = request_.run_dir / relative, partial = request_.run_dir / (relative + ".partial.png");
    WriteImage(partial.string(), image);
    fs::rename(partial, path);
  }

  // Each extracted edge point against the nearest true one (the visible
  // edge's crossing of the needle's image, TrueNeedleView), and how many
  // true edges in view lie between the first and the last extracted one
  // (more than the points found: an edge was skipped).
  static json EdgePointErrors(const track_needle::FrameResult& tracked, const std::optional<TrueNeedleView>& view) {
    json out = json::array();
    if (!tracked.found || !view) return out;
    for (const Eigen::Vector2d& q : tracked.edge_points_px) {
      Eigen::Vector2d best = Eigen::Vector2d::Constant(1e9);
      for (const NeedleEdgeView& e : view->edges)
        if ((e.centreline_pixel - q).norm() < best.norm()) best = q - e.centreline_pixel;
      out.push_back({best.x(), best.y()});
    }
    return out;
  }

  // The simulation's truth: where the needle's axis crosses the image
  // plane, and the true errors of the two measurements.
  json Truth(const NeedleTarget& needle, const BModeFrame& frame, const json& tracked, const json& segmented,
             double lateral, double depth) const {
    const NeedleCrossingTruth c = rig_.setup.twin->NeedleCrossing(needle, RigidTransform());
    json t = {{"GROUND_TRUTH", "simulation truth for tests; never an input of the evaluation"},
              {"lateral_stage_true", lateral},
              {"depth_stage_true", depth},
              {"crossing_mm", Vec(c.image_mm)},
              {"crossing_px", Vec(c.pixel)},
              {"crossing_in_image", c.in_image},
              {"tilt_deg", c.tilt_rad * 180 / M_PI},
              {"echo_rendered", !frame.needles.empty()}};
    if (tracked.contains("intersection_mm"))
      t["tracker_error_mm"] = Vec(VecOf(tracked.at("intersection_mm")) - c.image_mm);
    if (segmented.contains("image_mm"))
      t["segmentation_error_mm"] = Vec(VecOf(segmented.at("image_mm")) - c.image_mm);
    return t;
  }

  Rig& rig_;
  int total_;
};

// The frames recorded by samples the run log holds (a later one was never
// logged: its step runs again).
json LoggedFrames(const fs::path& run_dir) {
  if (!fs::exists(RunLogIn(run_dir))) return json::array();
  std::set<uint64_t> logged;
  for (const json& r : ReadSamples(RunLogIn(run_dir)))
    if (r.at("device") == kSampleDevice) logged.insert(r.at("step").get<uint64_t>());
  json out = json::array();
  for (const json& f : ReadNeedleFrames(run_dir))
    if (logged.contains(f.at("step").get<uint64_t>())) out.push_back(f);
  return out;
}

// ---------------------------------------------------------------- the error budget

Eigen::Vector2d ToVector2(const std::optional<Eigen::Vector3d>& p) {
  if (!p) return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  return p->head<2>();
}

// The intersection of the tracked needle with the image plane for the
// given calibration and edge points (NaN when no pose).
Eigen::Vector2d Intersection(const track_needle::TrackerCalibration& c, const std::vector<Eigen::Vector2d>& points,
                             const track_needle::TrackOptions& options) {
  const track_needle::FrameResult r = track_needle::TrackPoints("budget", points, c, options);
  return r.found ? ToVector2(r.intersection_mm) : ToVector2(std::nullopt);
}

RigidTransform Perturbed(const RigidTransform& T, const Eigen::VectorXd& xi, PerturbationSide side) {
  const RigidTransform E = RigidTransform::Exp(xi.head<6>());
  return side == PerturbationSide::kLeft ? E * T : T * E;
}

chain::ErrorBudget Budget(const json& frames, const NeedleCameraTracker& tracker, const DocumentCovariances& cov,
                          const Eigen::Vector2d& segmentation_sigma, double measured_rms) {
  const track_needle::TrackerCalibration& cal = tracker.calibration();
  const track_needle::TrackOptions& options = tracker.settings().track;
  const track_needle::UltrasoundImageCalibration& us = *cal.ultrasound;
  std::vector<Eigen::MatrixXd> intrinsics, c2t, i2t, edges, segmentation;
  for (const json& f : frames) {
    if (f.at("status") != "complete") continue;
    std::vector<Eigen::Vector2d> points;
    for (const json& q : f.at("tracked").at("edge_points_px")) points.push_back(VecOf(q));
    const Eigen::Vector2d pixel = VecOf(f.at("segmented").at("pixel"));
    const Eigen::Vector2d spacing(us.spacing_u_mm, us.spacing_v_mm);
    const auto error = [&](const track_needle::TrackerCalibration& c, const std::vector<Eigen::Vector2d>& q,
                           const Eigen::Vector2d& s) -> Eigen::VectorXd {
      return Intersection(c, q, options) - pixel.cwiseProduct(s);
    };
    if (const auto& sigma = tracker.intrinsics_covariance()) {
      const std::vector<double>& v = cal.lens.intrinsics();
      const Eigen::VectorXd x0 = Eigen::Map<const Eigen::VectorXd>(v.data(), long(v.size()));
      intrinsics.push_back(chain::PropagateSource(
          [&](const Eigen::VectorXd& x) {
            track_needle::TrackerCalibration c = cal;
            c.lens = LensModel(cal.lens.name(), std::vector<double>(x.data(), x.data() + x.size()), cal.lens.imager());
            return error(c, points, spacing);
          },
          x0, *sigma));
    }
    if (cov.camera_to_transducer)
      c2t.push_back(chain::PropagateSource(
          [&](const Eigen::VectorXd& xi) {
            track_needle::TrackerCalibration c = cal;
            c.T_transducer_camera = Perturbed(cal.T_transducer_camera, xi, cov.camera_to_transducer->side);
            return error(c, points, spacing);
          },
          Eigen::VectorXd::Zero(6), cov.camera_to_transducer->matrix));
    {
      Eigen::MatrixXd sigma = Eigen::MatrixXd::Zero(8, 8);
      if (cov.image_to_transducer) sigma.topLeftCorner<6, 6>() = cov.image_to_transducer->matrix;
      sigma(6, 6) = cov.spacing_sigma_mm.x() * cov.spacing_sigma_mm.x();
      sigma(7, 7) = cov.spacing_sigma_mm.y() * cov.spacing_sigma_mm.y();
      const PerturbationSide side = cov.image_to_transducer ? cov.image_to_transducer->side : PerturbationSide::kLeft;
      i2t.push_back(chain::PropagateSource(
          [&](const Eigen::VectorXd& x) {
            track_needle::TrackerCalibration c = cal;
            c.ultrasound->T_transducer_image = Perturbed(us.T_transducer_image, x, side);
            return error(c, points, spacing + x.tail<2>());
          },
          Eigen::VectorXd::Zero(8), sigma));
    }
    const double edge_sigma = tracker.settings().edge_sigma_px;
    Eigen::VectorXd q0(long(2 * points.size()));
    for (std::size_t i = 0; i < points.size(); ++i) q0.segment<2>(long(2 * i)) = points[i];
    edges.push_back(chain::PropagateSource(
        [&](const Eigen::VectorXd& q) {
          std::vector<Eigen::Vector2d> moved(points.size());
          for (std::size_t i = 0; i < points.size(); ++i) moved[i] = q.segment<2>(long(2 * i));
          return error(cal, moved, spacing);
        },
        q0, Eigen::MatrixXd::Identity(q0.size(), q0.size()) * edge_sigma * edge_sigma));
    segmentation.push_back(segmentation_sigma.cwiseAbs2().asDiagonal().toDenseMatrix());
  }
  std::vector<chain::BudgetTerm> terms;
  if (!intrinsics.empty()) terms.push_back(chain::MakeBudgetTerm("camera intrinsics", true, intrinsics));
  if (!c2t.empty()) terms.push_back(chain::MakeBudgetTerm("camera-to-transducer", true, c2t));
  terms.push_back(chain::MakeBudgetTerm("image-to-transducer", true, i2t));
  terms.push_back(chain::MakeBudgetTerm("edge-point noise", false, edges));
  terms.push_back(chain::MakeBudgetTerm("ultrasound segmentation noise", false, segmentation));
  return chain::MakeErrorBudget("needle / image-plane intersection vs segmented point", std::move(terms), measured_rms);
}

json TruthSummary(const json& frames) {
  json samples = json::array();
  double track = 0, seg = 0, combined = 0;
  int n = 0;
  for (const json& f : frames) {
    if (f.at("status") != "complete") continue;
    const json& t = f.at("truth");
    const Eigen::VectorXd a = VecOf(t.at("tracker_error_mm")), b = VecOf(t.at("segmentation_error_mm"));
    samples.push_back({{"index", f.at("index")}, {"tracker_error_mm", t.at("tracker_error_mm")},
                       {"segmentation_error_mm", t.at("segmentation_error_mm")},
                       {"error_mm", (a - b).norm()}});
    track += a.squaredNorm();
    seg += b.squaredNorm();
    combined += (a - b).squaredNorm();
    ++n;
  }
  json out = {{"samples", samples}, {"count", n}};
  if (n > 0) {
    out["tracker_error_rms_mm"] = std::sqrt(track / n);
    out["segmentation_error_rms_mm"] = std::sqrt(seg / n);
    out["error_rms_mm"] = std::sqrt(combined / n);
  }
  return out;
}

}  // namespace

ChainRunResult RunStageStepsProtocol(const ChainRunRequest& request) {
  const BenchFile file = ReadBenchFile(request.bench_file);
  const std::string& source = file.source;
  const json& root = file.json;
  Rig rig;
  rig.bench = LoadBench(file);
  rig.camera_bench = ReadNeedleCameraBench(root, source);
  try {
    rig.setup = ReadSetup(JsonNode(root, source).At("stage_steps"), rig.bench);
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  }
  rig.bath.id = "water-bath";
  const StageStepsParams params = Parameters(root, request.parameters, source);
  const Protocol protocol = MakeStageStepsProtocol(params, rig.setup);

  if (request.calibrations.image_to_transducer.empty())
    throw track_needle::CalibrationRefused(
        "stage-steps needs the image-to-transducer document (cal-wedge's) to place the segmented point");
  const NeedleCameraTracker tracker(request.calibrations, rig.camera_bench.tracker);
  const DocumentCovariances covariances = ReadCovariances(request.calibrations);

  CheckRunFolder(request.run_dir, request.resume);
  fs::create_directories(request.run_dir / "frames");
  const int total = params.lateral_positions * int(params.depths.size());
  if (request.progress)
    request.progress("stage-steps: " + std::to_string(total) + " points, " + std::to_string(params.lateral_positions) +
                     " lateral steps of " + Figure(params.lateral_step_mm) + " mm at " +
                     std::to_string(params.depths.size()) + " depth(s); " +
                     (request.resume ? "resuming " : "starting ") + request.run_dir.string());
  ChainRunResult result;
  result.run = RunNeedleProtocol(request, rig.bench, protocol,
                                 std::make_shared<StageStepsDevice>(rig, protocol, tracker, request, total));

  // Everything below from the files the run wrote: a resumed run and an
  // uninterrupted one give the same figures.
  const json frames = LoggedFrames(request.run_dir);
  result.chain_log_file = NeedleChainLogFile(request.run_dir);
  // Read back from the file (a chain log without samples is not a log the
  // reader accepts: then the empty log itself).
  result.log = LogOf(rig.setup, frames);
  if (result.log.size() > 0) result.log = chain::ReadChainLog(result.chain_log_file);
  result.log.source = result.chain_log_file.string();
  std::string refused;
  int num_refused = 0;
  for (const json& f : frames)
    if (f.at("status") != "complete") {
      refused += "\n  sample " + std::to_string(f.at("index").get<int>()) + ": " + f.at("reason").get<std::string>();
      ++num_refused;
    }
  if (num_refused > 0 && result.run.status == RunStatus::completed)
    result.run.message = std::to_string(num_refused) + " sample(s) refused, left out of the chain log:" + refused;
  if (result.run.status == RunStatus::completed && result.log.size() < 3) {
    result.run.status = RunStatus::failed;
    result.run.message = "stage-steps: only " + std::to_string(result.log.size()) + " of " + std::to_string(total) +
                         " samples are complete (at least 3 are needed):" + refused;
  }
  if (result.log.size() >= 3) {
    const chain::ChainEvaluation evaluation = chain::EvaluateChainLog(result.log);
    result.budget = Budget(frames, tracker, covariances, rig.setup.segmentation_sigma_mm, evaluation.stage->error.rms);
  }
  result.truth = TruthSummary(frames);
  return result;
}

}  // namespace calbench::rigs
