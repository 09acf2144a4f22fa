#include "rigs/protocol/needle_bench.h"

#include <cmath>
#include <numbers>
#include <sstream>

#include "libcal/io/atomic_file.h"
#include "libcal/io/camera_model_reader.h"
#include "libcal/io/json_format.h"
#include "libcal/io/json_geometry.h"
#include "libcal/io/sha256.h"
#include "rigs/protocol/bench.h"

namespace calbench::rigs {

namespace fs = std::filesystem;
using nlohmann::json;

Needle NeedleCameraBench::NeedleAt(const Eigen::Vector3d& tip_camera, const Eigen::Vector3d& direction_camera) const {
  Needle n = needle;
  n.direction_camera = direction_camera.normalized();
  n.tip_camera = tip_camera;
  // The lamp as NeedleThrough places it for the point 30 mm up the needle
  // (the marked part the tracker sees).
  const Needle lit = NeedleThrough(tip_camera + 30 * n.direction_camera, std::acos(n.direction_camera.z()),
                                   std::atan2(n.direction_camera.y(), n.direction_camera.x()), 30);
  n.light_direction_camera = lit.light_direction_camera;
  return n;
}

namespace {

LensModel ReadTrueLens(const JsonNode& node, const std::string& source, std::string* name) {
  *name = node.NonEmptyString();
  if (*name == "needle-paper") return NeedlePaperCamera();
  fs::path file(*name);
  if (file.is_relative()) file = fs::path(source).parent_path() / file;
  try {
    const CameraModelFile c = ReadCameraModel(file);
    return LensModel(c.camera.lensmodel, c.camera.intrinsics,
                     ImagerSize{c.camera.imager_size[0], c.camera.imager_size[1]});
  } catch (const std::exception& e) {
    node.Fail(std::string("the true camera (\"needle-paper\" or a camera-model file) is not usable: ") + e.what());
  }
}

void ReadNeedleDesign(const JsonNode& n, Needle* needle) {
  CheckMembers(n, {"diameter_mm", "length_mm", "first_band_mm", "band_width_mm", "band_pitch_mm", "num_bands"});
  if (const auto v = n.Find("diameter_mm")) needle->diameter_mm = v->NumberIn(0.1, 10, "a needle diameter in mm");
  if (const auto v = n.Find("length_mm")) needle->length_mm = v->NumberIn(10, 1000, "a needle length in mm");
  if (const auto v = n.Find("first_band_mm")) needle->first_band_mm = v->NumberIn(0, 500, "mm from the tip");
  if (const auto v = n.Find("band_width_mm")) needle->band_width_mm = v->NumberIn(0.5, 100, "a band width in mm");
  if (const auto v = n.Find("band_pitch_mm")) needle->band_pitch_mm = v->NumberIn(1, 200, "a band pitch in mm");
  if (const auto v = n.Find("num_bands")) needle->num_bands = v->IntIn(1, 100, "a number of bands");
  if (!(needle->band_width_mm < needle->band_pitch_mm))
    n.Fail("band_width_mm must be smaller than band_pitch_mm (bare steel between the bands)");
}

void ReadRender(const JsonNode& n, RenderOptions* r) {
  CheckMembers(n, {"samples_per_axis", "blur_sigma_px", "read_noise_grey", "electrons_per_grey", "seed",
                     "ray_lattice_step_px"});
  if (const auto v = n.Find("ray_lattice_step_px"))
    r->ray_lattice_step_px = v->NumberIn(0.25, 16, "an unprojection lattice step of 0.25 .. 16 px");
  if (const auto v = n.Find("samples_per_axis")) r->samples_per_axis = v->IntIn(1, 16, "1 .. 16 samples per axis");
  if (const auto v = n.Find("blur_sigma_px")) r->blur_sigma_px = v->NumberIn(0, 20, "a blur of 0 .. 20 px");
  if (const auto v = n.Find("read_noise_grey")) r->read_noise_sigma = v->NumberIn(0, 100, "a noise in grey levels");
  if (const auto v = n.Find("electrons_per_grey"))
    r->electrons_per_grey = v->NumberIn(0, 1e6, "electrons per grey level (0: no shot noise)");
  if (const auto v = n.Find("seed")) r->seed = std::uint64_t(v->IntIn(0, 1 << 30, "a seed"));
}

NeedleClutter ReadClutter(const JsonNode& n) {
  CheckMembers(n, {"distance_mm", "size_mm", "shapes", "seed"});
  NeedleClutter c;
  if (const auto v = n.Find("distance_mm")) c.distance_mm = v->NumberIn(1, 1e4, "a distance in mm");
  if (const auto v = n.Find("size_mm")) {
    v->ArraySize(2);
    const double w = v->At(std::size_t(0)).NumberIn(1, 1e4, "a width in mm");
    const double h = v->At(std::size_t(1)).NumberIn(1, 1e4, "a height in mm");
    c.rect = {-w / 2, -h / 2, w / 2, h / 2};
  }
  if (const auto v = n.Find("shapes")) c.shapes = v->IntIn(0, 10000, "a number of shapes");
  if (const auto v = n.Find("seed")) c.seed = std::uint64_t(v->IntIn(0, 1 << 30, "a seed"));
  return c;
}

NeedleTrackerSettings TrackerSettingsFor(const Needle& needle, const std::optional<JsonNode>& n) {
  NeedleTrackerSettings s;
  // The needle's data sheet: every band edge from the tip.
  const std::vector<double> edges = needle.EdgePositionsMm();
  s.track.markings.tip_to_first_edge_mm = edges.front();
  for (std::size_t i = 1; i < edges.size(); ++i) s.track.markings.spacings_mm.push_back(edges[i] - edges[i - 1]);
  s.track.spacing_mm = edges.size() > 1 ? edges[1] - edges[0] : 10;
  s.track.needle_radius_mm = needle.radius_mm();
  if (!n) return s;
  CheckMembers(*n, {"min_peak_distance_px", "min_edge_points", "max_reprojection_px", "refine", "edge_sigma_px"});
  if (const auto v = n->Find("min_edge_points")) s.extraction.min_edge_points = v->IntIn(3, 50, "3 .. 50 edge points");
  if (const auto v = n->Find("max_reprojection_px"))
    s.max_reprojection_px = v->NumberIn(0.01, 100, "a reprojection error in px");
  if (const auto v = n->Find("min_peak_distance_px"))
    s.extraction.min_peak_distance_px = v->NumberIn(2, 2000, "a peak distance in px");
  if (const auto v = n->Find("refine")) s.track.refine = v->Bool();
  if (const auto v = n->Find("edge_sigma_px")) s.edge_sigma_px = v->NumberIn(0, 20, "an edge-point noise in px");
  s.track.refinement.edge_sigma_px = s.edge_sigma_px > 0 ? s.edge_sigma_px : 1;
  return s;
}

}  // namespace

NeedleCameraBench ReadNeedleCameraBench(const json& root, const std::string& source) {
  try {
    const JsonNode section = JsonNode(root, source).At("needle_camera");
    CheckMembers(section, {"camera", "T_transducer_camera", "needle", "render", "clutter", "tracker"});
    NeedleCameraBench b;
    b.source = source;
    b.true_lens = ReadTrueLens(section.At("camera"), source, &b.camera);
    b.T_transducer_camera = ReadRigidTransform(section.At("T_transducer_camera"));
    if (const auto n = section.Find("needle")) ReadNeedleDesign(*n, &b.needle);
    if (const auto r = section.Find("render")) ReadRender(*r, &b.render);
    if (const auto c = section.Find("clutter")) b.clutter = ReadClutter(*c);
    b.tracker = TrackerSettingsFor(b.needle, section.Find("tracker"));
    return b;
  } catch (const DocumentError& e) {
    throw BenchError(e.what());
  }
}

std::string ReadBenchAxis(const Bench& bench, const JsonNode& n, NeedleAxisKind kind, bool simulated) {
  const auto of_kind = [&](const std::string& name) {
    if (!bench.devices.axes.contains(name)) return false;
    const bool rotary = dynamic_cast<const RotaryAxis*>(bench.devices.axes.at(name).get()) != nullptr;
    return rotary == (kind == NeedleAxisKind::kRotary);
  };
  const auto is = [&](const std::string& name) {
    return of_kind(name) && (!simulated || bench.carriages.contains(name));
  };
  const std::string type = kind == NeedleAxisKind::kRotary ? "rotary_axis" : "linear_axis";
  const std::string name = n.NonEmptyString();
  if (is(name)) return name;
  std::string names;
  for (const auto& [other, axis] : bench.devices.axes)
    if (is(other)) names += (names.empty() ? "" : ", ") + other;
  const std::string which = std::string(simulated ? "simulated " : "") + type;
  n.Fail("\"" + name + "\" is not a " + which + " of this bench's devices" +
         (of_kind(name) ? " (the needle twin needs its true position)" : "") + "; name one of its " + which +
         " devices: " + (names.empty() ? "(none)" : names));
}

json LoadNeedleBenchFile(const fs::path& file, Bench* bench, NeedleCameraBench* camera) {
  const BenchFile f = ReadBenchFile(file);
  *bench = LoadBench(f);
  *camera = ReadNeedleCameraBench(f.json, f.source);
  return f.json;
}

// ---------------------------------------------------------------- the twin

NeedleBenchCamera::NeedleBenchCamera(const NeedleCameraBench& bench)
    : bench_(bench), camera_(std::make_unique<SimulatedCamera>("needle-bench", bench.true_lens, bench.render)) {}

NeedleBenchCamera::Shot NeedleBenchCamera::Render(const Scene& fixtures, const std::optional<Needle>& needle,
                                                  std::uint64_t key) {
  Scene scene = fixtures;
  if (bench_.clutter) {
    const NeedleClutter& c = *bench_.clutter;
    scene.AddClutter(RandomClutterPlane(RigidTransform(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, c.distance_mm)),
                                        c.rect, c.shapes, c.seed));
  }
  int needle_index = -1;
  if (needle) needle_index = scene.AddNeedle(*needle);
  camera_->SetScene(std::move(scene));
  Shot shot;
  shot.image = camera_->ApplySensor(camera_->RenderIrradiance(), bench_.render.seed * 1000003 + key);
  if (needle_index >= 0) shot.needle = camera_->TrueNeedle(needle_index);
  return shot;
}

// ---------------------------------------------------------------- the tracker

NeedleCameraTracker::NeedleCameraTracker(const ChainCalibrations& calibrations, NeedleTrackerSettings settings)
    : calibration_(track_needle::LoadTrackerCalibration({calibrations.camera_intrinsics.string(),
                                                         calibrations.camera_to_transducer.string(),
                                                         calibrations.image_to_transducer.string()})),
      settings_(std::move(settings)) {
  // Readable: LoadTrackerCalibration has just read it.
  intrinsics_covariance_ = ReadCameraModel(calibrations.camera_intrinsics).camera.intrinsics_covariance;
}

track_needle::FrameResult NeedleCameraTracker::Track(const std::string& frame, const ImageU8& image) const {
  track_needle::CheckImageSize(calibration_, image.width, image.height, frame);
  const NeedleExtraction x = ExtractNeedleFeatures(image, settings_.extraction);
  if (x.found && !x.edges.front().to_black) {
    track_needle::FrameResult r;
    r.frame = frame;
    r.reason = "the first marking edge from the tip turns bare, not black: the tip's first band is not in "
               "view, so the tip cannot be placed (a band off)";
    return r;
  }
  track_needle::FrameResult r = track_needle::TrackExtraction(frame, x, calibration_, settings_.track);
  if (r.found && r.pose.reprojection_rms_px > settings_.max_reprojection_px) {
    std::ostringstream m;
    m << "the pose reprojects its " << r.edge_points_px.size() << " edge points with " << r.pose.reprojection_rms_px
      << " px RMS, above " << settings_.max_reprojection_px
      << " px: the edges found are not the needle's equally spaced markings";
    r.found = false;
    r.reason = m.str();
  }
  return r;
}

std::optional<NeedleCameraTracker::Tip> NeedleCameraTracker::TipFrom(const LensModel& lens,
                                                            const std::vector<Eigen::Vector2d>& points) const {
  track_needle::TrackerCalibration c = calibration_;
  c.lens = lens;
  const track_needle::FrameResult r = track_needle::TrackPoints("budget", points, c, settings_.track);
  if (!r.found) return std::nullopt;
  return Tip{r.pose.tip_camera, r.pose.direction_camera};
}

RigidTransform NeedlePoseFromTip(const Eigen::Vector3d& tip, const Eigen::Vector3d& direction) {
  const Eigen::Vector3d z = direction.normalized();
  const Eigen::Vector3d helper = std::abs(z.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  const Eigen::Vector3d x = (helper - helper.dot(z) * z).normalized();
  Eigen::Matrix3d R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return RigidTransform(R, tip);
}

// ---------------------------------------------------------------- run folder

fs::path NeedleChainLogFile(const fs::path& run_dir) { return run_dir / "chain-log.csv"; }
fs::path NeedleFramesFile(const fs::path& run_dir) { return run_dir / "frames.json"; }

namespace {

// A derived file, rebuilt after every frame: no backup of the last one.
void Replace(const fs::path& file, const std::string& contents) {
  const WriteResult w = WriteFileAtomically(file, contents, {.force = true});
  if (w.backup) fs::remove(*w.backup);
}

}  // namespace

chain::ChainLog WriteNeedleRunFiles(const fs::path& run_dir, const chain::ChainLog& log, const json& frames,
                                    const std::string& source) {
  Replace(NeedleFramesFile(run_dir), FormatJson(frames) + "\n");
  if (log.size() == 0) return log;  // a chain log holds at least one sample
  const std::string csv = chain::ChainLogCsv(log);
  Replace(NeedleChainLogFile(run_dir), csv);
  chain::ChainLog back = chain::ParseChainLogCsv(csv, source);
  return back;
}

json ReadNeedleFrames(const fs::path& run_dir) {
  if (!fs::exists(NeedleFramesFile(run_dir))) return json::array();
  return ReadJsonFile(NeedleFramesFile(run_dir).string());
}

json Vec3Json(const Eigen::Vector3d& v) { return {v.x(), v.y(), v.z()}; }
Eigen::Vector3d Vec3Of(const json& a) { return {a.at(0).get<double>(), a.at(1).get<double>(), a.at(2).get<double>()}; }

json TrackedJson(const track_needle::FrameResult& r) {
  json j = {{"found", r.found}};
  if (!r.found) {
    j["reason"] = r.reason;
    return j;
  }
  json points = json::array();
  for (const Eigen::Vector2d& q : r.edge_points_px) points.push_back({q.x(), q.y()});
  j["edge_points_px"] = points;
  j["tip"] = Vec3Json(r.pose.tip_camera);
  j["direction"] = Vec3Json(r.pose.direction_camera);
  j["reprojection_rms_px"] = r.pose.reprojection_rms_px;
  return j;
}

std::vector<Eigen::Vector2d> EdgePointsOf(const json& frame) {
  std::vector<Eigen::Vector2d> out;
  for (const json& q : frame.at("tracked").at("edge_points_px")) out.push_back({q.at(0).get<double>(), q.at(1).get<double>()});
  return out;
}

RunResult RunNeedleProtocol(const ChainRunRequest& request, Bench& bench, const Protocol& protocol,
                            std::shared_ptr<PositionReference> device) {
  CheckRunFolder(request.run_dir, request.resume);
  fs::create_directories(request.run_dir);
  RunInfo info;
  info.operator_name = request.operator_name;
  info.bench_file = request.bench_file;
  info.bench_sha256 = bench.sha256;
  RunControl own;
  RunControl& control = request.control ? *request.control : own;
  return RunWithDevice(request.resume, protocol, bench.devices, info, request.run_dir, control, std::move(device));
}

NeedleFrameDevice::NeedleFrameDevice(std::string name, std::string action, const Protocol& protocol,
                                     const NeedleCameraBench& camera, const NeedleCameraTracker& tracker,
                                     const ChainRunRequest& request, std::shared_ptr<Clock> clock)
    : PositionReference(std::move(name)),
      protocol_(protocol),
      tracker_(tracker),
      request_(request),
      twin_(camera),
      frames_(ReadNeedleFrames(request.run_dir)),
      action_(std::move(action)),
      clock_(std::move(clock)) {
  for (const json& f : frames_) time_offset_ = std::max(time_offset_, f.at("time_s").get<double>());
}

double NeedleFrameDevice::measure(uint64_t k) {
  require_active(action_.c_str());
  json kept = json::array();
  for (const json& f : frames_)
    if (f.at("step").get<uint64_t>() < k) kept.push_back(f);
  frames_ = std::move(kept);
  json record = {{"step", k}, {"time_s", time_offset_ + clock_->now_s()}};
  const Measured m = Record(k, protocol_.steps.at(k).tags, &record);
  frames_.push_back(std::move(record));
  WriteNeedleRunFiles(request_.run_dir, ChainLogOf(frames_), frames_, NeedleChainLogFile(request_.run_dir).string());
  if (request_.progress && !m.progress.empty()) request_.progress(m.progress);
  return m.value;
}

std::string DescribeTracked(const track_needle::FrameResult& r) {
  std::ostringstream line;
  if (r.found)
    line << r.edge_points_px.size() << " edges, tip " << r.pose.tip_camera.transpose() << " mm";
  else
    line << "skipped: " << r.reason;
  return line.str();
}

void NoteSkipped(const json& frame, const std::string& what, std::string* skipped) {
  *skipped += (skipped->empty() ? "" : "; ") + what + " (step " + std::to_string(frame.at("step").get<int>()) +
              "): " + frame.at("tracked").at("reason").get<std::string>();
}

json MergeParameters(const json& defaults, const std::optional<JsonNode>& acquisition, const json& overrides,
                     const std::string& protocol) {
  json p = defaults;
  std::string keys;
  for (const auto& [k, v] : defaults.items()) keys += (keys.empty() ? "" : ", ") + k;
  if (acquisition) {
    acquisition->RequireObject();
    for (const auto& [key, value] : acquisition->value().items()) {
      if (!defaults.contains(key)) acquisition->At(key).Fail("unknown " + protocol + " parameter (" + keys + ")");
      p[key] = value;
    }
  }
  if (!overrides.is_object()) throw std::invalid_argument(protocol + " parameters: expected an object");
  for (const auto& [key, value] : overrides.items()) {
    if (!defaults.contains(key))
      throw std::invalid_argument(protocol + " parameters: unknown parameter \"" + key + "\" (" + keys + ")");
    p[key] = value;
  }
  return p;
}

}  // namespace calbench::rigs
