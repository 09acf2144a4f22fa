#include "libcal/marker/volume_recording.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <numbers>

#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"

namespace calbench {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr double kDeg = std::numbers::pi / 180;
constexpr const char* kKind = "marker-volume-location";

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

Eigen::Vector3d ReadVec(const JsonNode& n, double lo, double hi, const std::string& what) {
  n.ArraySize(3);
  Eigen::Vector3d v;
  for (std::size_t i = 0; i < 3; ++i) v[long(i)] = n.At(i).NumberIn(lo, hi, what);
  return v;
}

}  // namespace

std::string VolumeLocationFolder(const std::string& set, int index) {
  char b[64];
  std::snprintf(b, sizeof b, "%s-%02d", set.c_str(), index);
  return b;
}

std::string VolumeFrameFile(int frame) {
  char b[32];
  std::snprintf(b, sizeof b, "frame-%03d.mha", frame);
  return b;
}

json VolumeManifestToJson(const VolumeLocationManifest& m) {
  json frames = json::array();
  for (const VolumeRecordingFrame& f : m.frames)
    frames.push_back({{"file", f.file}, {"theta_rad", f.theta}, {"t_mm", f.t}, {"time_s", f.time_s}});
  json tracking = {{"surface_radius_mm", m.tracking.surface_radius_mm ? json(*m.tracking.surface_radius_mm) : json(nullptr)},
                   {"min_ridge_height_mm", m.tracking.min_ridge_height_mm},
                   {"max_residual_mm", m.tracking.max_residual_mm},
                   {"prior_sigma_mm", m.tracking.prior_sigma_mm ? json(*m.tracking.prior_sigma_mm) : json(nullptr)},
                   {"prior_margin_mm", m.tracking.prior_margin_mm},
                   {"seed", m.tracking.seed}};
  return {{"kind", kKind},
          {"version", kVolumeRecordingVersion},
          {"units", {{"length", "mm"}, {"angle", "rad"}, {"phi", "deg"}, {"time", "s"}}},
          {"set", m.set},
          {"index", m.index},
          {"location", {{"x_mm", m.where.x}, {"z_mm", m.where.z}, {"phi_deg", m.where.phi / kDeg}}},
          {"shape", m.shape_id},
          {"ridges", m.ridges},
          {"ridge_noise_mm", m.ridge_noise_mm},
          {"probe", {{"id", m.probe_id}, {"apex_im", Vec(m.apex_im)}}},
          {"volume", {{"size", m.size}, {"spacing", Vec(m.spacing)}, {"origin_im", Vec(m.origin_im)}}},
          {"instrument", {{"tip_direction_im", Vec(m.tip_direction_im)}, {"shaft_radius_mm", m.shaft_radius_mm}}},
          {"tracking", tracking},
          {"frames", frames}};
}

VolumeLocationManifest VolumeManifestFromJson(const json& j, const std::string& source) {
  const JsonNode root(j, source);
  root.RequireObject();
  if (root.At("kind").String() != kKind) root.At("kind").FailExpected(std::string("\"") + kKind + "\"");
  if (root.At("version").Integer() != kVolumeRecordingVersion)
    root.At("version").Fail("version " + std::to_string(kVolumeRecordingVersion) + " is the one this tool reads");
  if (const auto units = root.Find("units")) {
    const std::map<std::string, std::string> expected{{"length", "mm"}, {"angle", "rad"}, {"phi", "deg"}, {"time", "s"}};
    for (const auto& [key, unit] : expected)
      if (const auto u = units->Find(key); u && u->String() != unit)
        u->Fail("is \"" + u->String() + "\"; convert to " + unit + " (the only unit read)");
  }
  VolumeLocationManifest m;
  m.set = root.At("set").String();
  if (m.set != "calibration" && m.set != "validation") root.At("set").FailExpected("\"calibration\" or \"validation\"");
  m.index = root.At("index").IntIn(0, 100000, "a location index");
  const JsonNode where = root.At("location");
  m.where.x = where.At("x_mm").NumberIn(-1000, 1000, "a lateral position in mm");
  m.where.z = where.At("z_mm").NumberIn(-1000, 1000, "a depth in mm");
  m.where.phi = where.At("phi_deg").NumberIn(-89.9, 89.9, "a pitch in degrees (the shaft must cross y = 0)") * kDeg;
  m.shape_id = root.At("shape").NonEmptyString();
  m.ridges = root.At("ridges").IntIn(2, kMaxMarkerRidges, "a ridge count");
  m.ridge_noise_mm = root.Find("ridge_noise_mm") ? root.At("ridge_noise_mm").NumberIn(0, 10, "a ridge noise in mm") : 0;
  const JsonNode probe = root.At("probe");
  m.probe_id = probe.Find("id") ? probe.At("id").String() : "";
  m.apex_im = ReadVec(probe.At("apex_im"), -1e4, 1e4, "an apex coordinate in mm");
  const JsonNode volume = root.At("volume");
  const JsonNode size = volume.At("size");
  size.ArraySize(3);
  for (std::size_t a = 0; a < 3; ++a) m.size[a] = size.At(a).IntIn(1, kMaxVolumeSide, "a voxel count");
  m.spacing = ReadVec(volume.At("spacing"), 1e-4, 100, "a voxel spacing in mm");
  m.origin_im = ReadVec(volume.At("origin_im"), -1e4, 1e4, "an origin coordinate in mm");
  const JsonNode instrument = root.At("instrument");
  const JsonNode tip = instrument.At("tip_direction_im");
  m.tip_direction_im = ReadVec(tip, -1e3, 1e3, "a direction component");
  if (!(m.tip_direction_im.norm() > 1e-9)) tip.Fail("the tip direction must not be zero");
  m.tip_direction_im.normalize();
  m.shaft_radius_mm = instrument.At("shaft_radius_mm").NumberIn(0.05, 50, "a shaft radius in mm");
  if (const auto t = root.Find("tracking")) {
    t->RequireObject();
    if (const auto v = t->Find("surface_radius_mm"))
      m.tracking.surface_radius_mm = v->value().is_null()
                                         ? std::nullopt
                                         : std::optional<double>(v->NumberIn(0.05, 50, "a surface radius in mm"));
    if (const auto v = t->Find("min_ridge_height_mm")) m.tracking.min_ridge_height_mm = v->NumberIn(0, 5, "a height in mm");
    if (const auto v = t->Find("max_residual_mm")) m.tracking.max_residual_mm = v->NumberIn(0.01, 5, "a residual in mm");
    if (const auto v = t->Find("prior_sigma_mm"))
      m.tracking.prior_sigma_mm = v->value().is_null() ? std::nullopt
                                                       : std::optional<double>(v->NumberIn(0.1, 50, "a sigma in mm"));
    if (const auto v = t->Find("prior_margin_mm")) m.tracking.prior_margin_mm = v->NumberIn(0, 100, "a margin in mm");
    if (const auto v = t->Find("seed")) {
      if (!v->value().is_number_unsigned()) v->FailExpected("a seed, an integer >= 0");
      m.tracking.seed = v->value().get<std::uint64_t>();
    }
  }
  const JsonNode frames = root.At("frames");
  const std::size_t count = frames.ArraySize();
  if (count == 0) frames.Fail("no frames");
  for (std::size_t k = 0; k < count; ++k) {
    const JsonNode f = frames.At(k);
    VolumeRecordingFrame frame;
    frame.file = f.At("file").NonEmptyString();
    if (fs::path(frame.file).is_absolute() || frame.file.find("..") != std::string::npos)
      f.At("file").Fail("must be a file name inside the location's folder");
    frame.theta = f.At("theta_rad").NumberIn(-1e4, 1e4, "a roll reading in rad");
    frame.t = f.Find("t_mm") ? f.At("t_mm").NumberIn(-1e3, 1e3, "a shaft displacement in mm") : 0;
    frame.time_s = f.At("time_s").NumberIn(0, 1e7, "a time in s");
    if (k > 0 && !(frame.time_s > m.frames.back().time_s)) f.At("time_s").Fail("times must increase");
    m.frames.push_back(std::move(frame));
  }
  return m;
}

VolumeLocationManifest ReadVolumeManifest(const fs::path& location_dir) {
  const fs::path file = location_dir / kVolumeManifestName;
  return VolumeManifestFromJson(ReadJsonFile(file.string()), file.string());
}

WriteResult WriteVolumeManifest(const fs::path& location_dir, const VolumeLocationManifest& manifest,
                                const WriteOptions& options) {
  return WriteFileAtomically(location_dir / kVolumeManifestName, FormatJson(VolumeManifestToJson(manifest)) + "\n",
                             options);
}

std::vector<fs::path> ListVolumeLocations(const fs::path& dir) {
  if (!fs::is_directory(dir)) throw VolumeRecordingError(dir.string() + ": not a folder of recorded locations");
  std::vector<fs::path> out;
  for (const fs::directory_entry& e : fs::directory_iterator(dir))
    if (e.is_directory() && fs::exists(e.path() / kVolumeManifestName)) out.push_back(e.path());
  std::sort(out.begin(), out.end());
  if (out.empty())
    throw VolumeRecordingError(dir.string() + ": holds no location folder with a " + kVolumeManifestName +
                               " (README: recording volumes)");
  return out;
}

void CheckRecordedGeometry(const VolumeLocationManifest& m, const Volume& v, const std::string& source) {
  const auto triple = [](const auto& a) {
    return std::to_string(a[0]) + " x " + std::to_string(a[1]) + " x " + std::to_string(a[2]);
  };
  if (v.size != m.size)
    throw VolumeError(source, "size " + triple(v.size) + " voxels, the manifest says " + triple(m.size));
  for (int a = 0; a < 3; ++a) {
    if (std::abs(v.spacing[a] - m.spacing[a]) > 1e-4 * m.spacing[a])
      throw VolumeError(source, "spacing " + triple(v.spacing) + " mm, the manifest says " + triple(m.spacing));
    if (std::abs(v.origin[a] - m.origin_im[a]) > 1e-3)
      throw VolumeError(source, "origin (Offset) " + triple(v.origin) + " mm, the manifest says " + triple(m.origin_im));
  }
}

Volume ReadRecordedVolume(const VolumeLocationManifest& m, const fs::path& location_dir, std::size_t frame) {
  const std::string file = (location_dir / m.frames.at(frame).file).string();
  Volume v = ReadVolumeFile(file);
  CheckRecordedGeometry(m, v, file);
  return v;
}

TurnTrackingOptions RecordedTrackingOptions(const VolumeLocationManifest& m, const MarkerShape& nominal) {
  TurnTrackingOptions o;
  o.tracker.segmentation.apex = m.apex_im;
  o.tracker.segmentation.tip_direction = m.tip_direction_im;
  o.tracker.detection.surface_radius_mm = m.tracking.surface_radius_mm.value_or(m.shaft_radius_mm);
  o.tracker.detection.min_height_mm = m.tracking.min_ridge_height_mm;
  o.tracker.max_residual_mm = m.tracking.max_residual_mm;
  o.tracker.shaft_radius_mm = m.shaft_radius_mm;
  o.tracker.segmentation.seed = m.tracking.seed;
  if (m.tracking.prior_sigma_mm) {
    // The design's mean ridge positions over the turn.
    constexpr int kSamples = 64;
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(nominal.ridges());
    for (int k = 0; k < kSamples; ++k) mean += nominal.Value(2 * std::numbers::pi * k / kSamples) / kSamples;
    o.initial_ridges = RidgePrediction{mean, *m.tracking.prior_sigma_mm, m.tracking.prior_margin_mm};
  }
  return o;
}

TurnTrack TrackRecordedLocation(const PoseSolver& solver, const VolumeLocationManifest& m,
                                const TurnVolumeReader& read_volume) {
  std::vector<TurnReading> readings;
  for (const VolumeRecordingFrame& f : m.frames) readings.push_back({f.time_s, f.theta, f.t});
  VolumeGeometry geometry;
  geometry.size = m.size;
  geometry.spacing = m.spacing;
  geometry.apex = m.apex_im;
  return TrackTurn(solver, m.where, readings, read_volume, geometry, RecordedTrackingOptions(m, solver.shape()));
}

int TrackedFrames(const TurnTrack& track) {
  const std::vector<RidgeSample>& samples = track.recording.samples;
  if (samples.empty()) return 0;
  int fewest = int(samples.size());
  for (long i = 0; i < samples.front().l.size(); ++i) {
    int seen = 0;
    for (const RidgeSample& s : samples) seen += i < s.l.size() && std::isfinite(s.l[i]) ? 1 : 0;
    fewest = std::min(fewest, seen);
  }
  return fewest;
}

std::string TrackedLocationProblem(const TurnTrack& track, const VolumeLocationManifest& m, int min_ridge_samples) {
  const int needed = m.set == "calibration" ? min_ridge_samples : 1;
  const int tracked = TrackedFrames(track);
  if (track.ok() && tracked >= needed) return "";
  std::string s = "too few tracked frames: a ridge in " + std::to_string(tracked) + " of " +
                  std::to_string(m.frames.size()) + " frames (needs " + std::to_string(needed) + ")";
  if (!track.ok()) s += "; " + track.reason;
  for (TurnFrameStatus status : {TurnFrameStatus::kUnreadable, TurnFrameStatus::kWrongGeometry,
                                 TurnFrameStatus::kNotDetected, TurnFrameStatus::kShapeMismatch,
                                 TurnFrameStatus::kJump}) {
    if (const int c = track.Count(status)) s += ", " + std::to_string(c) + " " + ToString(status);
  }
  for (const TurnFrame& f : track.frames) {
    if (f.status == TurnFrameStatus::kUnreadable || f.status == TurnFrameStatus::kWrongGeometry) {
      s += "; first: " + f.detail;
      break;
    }
  }
  return s;
}

}  // namespace calbench
