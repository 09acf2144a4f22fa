#include "libcal/marker/ridge_recording.h"

#include <charconv>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <sstream>

#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"
#include "libcal/io/text_fields.h"

namespace calbench {
namespace {

using Json = nlohmann::json;

constexpr std::string_view kFormat = "calbench-ridge-recording";
// A 15-location recording of 3 turns at 30 volumes/s is ~1 MB; far above
// anything a bench writes, far below what would hurt.
constexpr std::uintmax_t kMaxCsvBytes = 128u << 20;

Json LocationToJson(const LocationRecording& r, int n, const std::string& what) {
  if (!std::isfinite(r.where.x) || !std::isfinite(r.where.z) || !std::isfinite(r.where.phi)) {
    throw std::invalid_argument(what + ": the location is not finite");
  }
  Json frames = Json::array();
  for (std::size_t k = 0; k < r.samples.size(); ++k) {
    const RidgeSample& s = r.samples[k];
    if (s.l.size() != n || !std::isfinite(s.theta) || !std::isfinite(s.t)) {
      throw std::invalid_argument(what + ", frame " + std::to_string(k) + ": needs a finite theta, t and " +
                                  std::to_string(n) + " ridge positions");
    }
    Json f = Json::array({s.theta, s.t});
    for (Eigen::Index i = 0; i < s.l.size(); ++i) {
      if (std::isfinite(s.l(i))) {
        f.push_back(s.l(i));
      } else {
        f.push_back(nullptr);
      }
    }
    frames.push_back(std::move(f));
  }
  return {{"x", r.where.x}, {"z", r.where.z}, {"phi", r.where.phi}, {"frames", std::move(frames)}};
}

Json LocationsToJson(const std::vector<LocationRecording>& set, int n, const std::string& name) {
  Json out = Json::array();
  for (std::size_t m = 0; m < set.size(); ++m) {
    out.push_back(LocationToJson(set[m], n, name + " location " + std::to_string(m)));
  }
  return out;
}

LocationRecording LocationFromJson(const JsonNode& node, int n, const std::string& set, std::size_t m) {
  LocationRecording r;
  r.where.x = node.At("x").NumberIn(-1e4, 1e4, "an image x in mm");
  r.where.z = node.At("z").NumberIn(-1e4, 1e4, "an image z in mm");
  r.where.phi = node.At("phi").NumberIn(-std::numbers::pi, std::numbers::pi, "a pitch in rad, -pi .. pi");
  const JsonNode frames = node.At("frames");
  const std::size_t count = frames.ArraySize();
  if (count == 0) frames.Fail(set + " location " + std::to_string(m) + " has no frames: record the turns again");
  r.samples.reserve(count);
  for (std::size_t k = 0; k < count; ++k) {
    const JsonNode frame = frames.At(k);
    if (!frame.value().is_array() || frame.value().size() != static_cast<std::size_t>(n) + 2) {
      frame.Fail(set + " location " + std::to_string(m) + ", frame " + std::to_string(k) +
                 ": expected [theta, t, l_1 .. l_" + std::to_string(n) + "] (" + std::to_string(n + 2) +
                 " values; marker/ridges is " + std::to_string(n) + "), got " + DescribeValue(frame.value()));
    }
    RidgeSample s;
    s.theta = frame.At(std::size_t{0}).Number();
    s.t = frame.At(std::size_t{1}).Number();
    s.l.resize(n);
    for (int i = 0; i < n; ++i) {
      const JsonNode li = frame.At(static_cast<std::size_t>(i) + 2);
      s.l(i) = li.value().is_null() ? std::numeric_limits<double>::quiet_NaN() : li.Number();
    }
    r.samples.push_back(std::move(s));
  }
  return r;
}

std::vector<LocationRecording> LocationsFromJson(const JsonNode& node, int n, const std::string& set) {
  std::vector<LocationRecording> out;
  for (std::size_t m = 0, count = node.ArraySize(); m < count; ++m) {
    out.push_back(LocationFromJson(node.At(m), n, set, m));
  }
  return out;
}

// --- CSV -------------------------------------------------------------------

std::vector<std::string_view> SplitCommas(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t begin = 0;
  while (true) {
    const std::size_t comma = line.find(',', begin);
    out.push_back(TrimField(line.substr(begin, comma == std::string_view::npos ? std::string_view::npos : comma - begin)));
    if (comma == std::string_view::npos) return out;
    begin = comma + 1;
  }
}

class CsvReader {
 public:
  CsvReader(std::string_view text, const std::string& source) : text_(text), source_(source) {}

  RidgeRecording Read() {
    std::istringstream lines{std::string(text_)};
    std::string line;
    int number = 0;
    bool have_columns = false;
    while (std::getline(lines, line)) {
      ++number;
      const std::string_view s = TrimField(line);
      if (s.empty()) continue;
      if (s.front() == '#') {
        Header(s.substr(1), number);
        continue;
      }
      if (!have_columns) {
        Columns(s, number);
        have_columns = true;
        continue;
      }
      Row(s, number);
    }
    if (!have_columns) Fail(0, "no column names: expected \"location,x_mm,z_mm,phi_deg,theta_rad,t_mm,l1,...\"");
    if (order_.empty()) Fail(0, "no frames after the column names");
    for (const std::string& label : order_) recording_.calibration.push_back(std::move(locations_[label]));
    return std::move(recording_);
  }

 private:
  [[noreturn]] void Fail(int line, const std::string& detail) const {
    throw RidgeRecordingError(source_ + (line > 0 ? ": line " + std::to_string(line) : "") + ": " + detail);
  }

  void Header(std::string_view s, int line) {
    const std::size_t colon = s.find(':');
    if (colon == std::string_view::npos) return;  // a plain comment
    const std::string key = AsciiLower(TrimField(s.substr(0, colon)));
    const std::string_view value = TrimField(s.substr(colon + 1));
    if (key == "shape") recording_.shape_id = std::string(value);
    if (key == "ridge_noise_mm") {
      const double v = Number(value, line, "ridge_noise_mm");
      if (v < 0) Fail(line, "ridge_noise_mm must be >= 0, got " + std::string(value));
      recording_.ridge_noise_mm = v;
    }
  }

  void Columns(std::string_view s, int line) {
    static const char* kFixed[] = {"location", "x_mm", "z_mm", "phi_deg", "theta_rad", "t_mm"};
    const std::vector<std::string_view> names = SplitCommas(s);
    const std::string expected = "expected the columns location,x_mm,z_mm,phi_deg,theta_rad,t_mm,l1,...,ln";
    if (names.size() < 8) Fail(line, expected + " (n >= 2 ridges), got \"" + std::string(s) + "\"");
    for (std::size_t c = 0; c < names.size(); ++c) {
      const std::string want = c < 6 ? kFixed[c] : "l" + std::to_string(c - 5);
      if (AsciiLower(names[c]) != want) {
        Fail(line, expected + ": column " + std::to_string(c + 1) + " is \"" + std::string(names[c]) +
                       "\", expected \"" + want + "\"");
      }
    }
    recording_.ridges = static_cast<int>(names.size()) - 6;
    if (recording_.ridges > kMaxMarkerRidges) {
      Fail(line, std::to_string(recording_.ridges) + " ridge columns; at most " + std::to_string(kMaxMarkerRidges));
    }
  }

  double Number(std::string_view field, int line, const std::string& column) const {
    double v = 0;
    const std::string f(field);
    const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
    if (ec != std::errc() || end != f.data() + f.size() || !std::isfinite(v)) {
      Fail(line, column + ": expected a number, got \"" + f + "\"");
    }
    return v;
  }

  void Row(std::string_view s, int line) {
    const int n = recording_.ridges;
    const std::vector<std::string_view> f = SplitCommas(s);
    if (f.size() != static_cast<std::size_t>(n) + 6) {
      Fail(line, std::to_string(f.size()) + " fields; the column names give " + std::to_string(n + 6));
    }
    const std::string label(f[0]);
    if (label.empty()) Fail(line, "location: empty label");
    const MarkerLocation where{Number(f[1], line, "x_mm"), Number(f[2], line, "z_mm"),
                               Number(f[3], line, "phi_deg") * std::numbers::pi / 180};
    RidgeSample sample{Number(f[4], line, "theta_rad"), Number(f[5], line, "t_mm"), Eigen::VectorXd(n)};
    for (int i = 0; i < n; ++i) {
      const std::string_view v = f[static_cast<std::size_t>(i) + 6];
      const std::string lower = AsciiLower(v);
      sample.l(i) = v.empty() || lower == "nan" || lower == "null"
                        ? std::numeric_limits<double>::quiet_NaN()
                        : Number(v, line, "l" + std::to_string(i + 1));
    }
    auto [it, added] = locations_.try_emplace(label);
    if (added) {
      order_.push_back(label);
      it->second.where = where;
      first_line_[label] = line;
    } else if (it->second.where.x != where.x || it->second.where.z != where.z || it->second.where.phi != where.phi) {
      Fail(line, "location " + label + " has x, z, phi different from its first row (line " +
                     std::to_string(first_line_[label]) + "): give each placement its own label");
    }
    it->second.samples.push_back(std::move(sample));
  }

  std::string_view text_;
  std::string source_;
  RidgeRecording recording_;
  std::map<std::string, LocationRecording> locations_;
  std::map<std::string, int> first_line_;
  std::vector<std::string> order_;
};

}  // namespace

Json RidgeRecordingToJson(const RidgeRecording& r) {
  if (r.ridges < 2 || r.ridges > kMaxMarkerRidges) {
    throw std::invalid_argument("ridge recording: " + std::to_string(r.ridges) + " ridges");
  }
  return {{"format", kFormat},
          {"version", kRidgeRecordingVersion},
          {"units", {{"length", "mm"}, {"angle", "rad"}}},
          {"marker", {{"shape_id", r.shape_id}, {"fixture", r.shape_fixture}, {"ridges", r.ridges}}},
          {"ridge_noise_mm", r.ridge_noise_mm},
          {"calibration", LocationsToJson(r.calibration, r.ridges, "calibration")},
          {"validation", LocationsToJson(r.validation, r.ridges, "validation")},
          {"provenance", ProvenanceToJson(r.provenance)}};
}

RidgeRecording RidgeRecordingFromJson(const Json& json, const std::string& source) {
  const JsonNode root(json, source);
  const JsonNode format = root.At("format");
  if (format.String() != kFormat) format.FailExpected("\"" + std::string(kFormat) + "\"");
  const JsonNode version = root.At("version");
  if (version.Integer() != kRidgeRecordingVersion) {
    version.Fail("version " + version.value().dump() + " is not supported (this reader reads version " +
                 std::to_string(kRidgeRecordingVersion) + "): use a matching calbench");
  }
  const JsonNode units = root.At("units");
  for (const auto& [key, unit] : {std::pair{"length", "mm"}, std::pair{"angle", "rad"}}) {
    const JsonNode u = units.At(key);
    if (u.String() != unit) u.Fail(std::string("expected \"") + unit + "\": convert the file's " + key + "s to " + unit);
  }
  RidgeRecording r;
  const JsonNode marker = root.At("marker");
  r.shape_id = marker.At("shape_id").String();
  r.shape_fixture = marker.At("fixture").String();
  r.ridges = marker.At("ridges").IntIn(2, kMaxMarkerRidges, "a ridge count");
  r.ridge_noise_mm = root.At("ridge_noise_mm").NumberIn(0, 100, "a ridge noise in mm");
  r.calibration = LocationsFromJson(root.At("calibration"), r.ridges, "calibration");
  r.validation = LocationsFromJson(root.At("validation"), r.ridges, "validation");
  r.provenance = ReadProvenance(root.At("provenance"));
  return r;
}

RidgeRecording ParseRidgeRecordingCsv(std::string_view text, const std::string& source) {
  return CsvReader(text, source).Read();
}

RidgeRecording ReadRidgeRecording(const std::filesystem::path& path) {
  const std::string name = path.string();
  const std::string text =
      ReadBoundedFile(name, kMaxCsvBytes, "larger than 128 MiB: not a ridge recording");
  const std::size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{') return RidgeRecordingFromJson(ParseJsonText(text, name), name);
  return ParseRidgeRecordingCsv(text, name);
}

WriteResult WriteRidgeRecording(const std::filesystem::path& path, const RidgeRecording& recording,
                                const WriteOptions& options) {
  static constexpr std::string_view kOrder[] = {"format",         "version",     "units",      "marker",
                                                "ridge_noise_mm", "calibration", "validation", "provenance",
                                                "x",              "z",           "phi",        "frames"};
  return WriteFileAtomically(path, FormatJson(RidgeRecordingToJson(recording), kOrder), options);
}

}  // namespace calbench
