#include "libcal/chain/chain_log.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <set>
#include <sstream>

#include "libcal/accuracy/measurement_file.h"  // MillimetresPer
#include "libcal/io/document_error.h"
#include "libcal/io/text_fields.h"

namespace calbench::chain {
namespace {

constexpr std::uintmax_t kMaxLogBytes = 256u << 20;
constexpr const char* kFormat = "calbench-chain-log";

[[noreturn]] void Fail(const std::string& message) { throw ChainLogError(message); }

std::optional<double> ParseNumber(std::string_view text) {
  std::string t(TrimField(text));
  if (!t.empty() && t[0] == '+') t.erase(0, 1);
  double v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc() || end != t.data() + t.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

const std::array<const char*, 6> kPoseSuffix = {"tx", "ty", "tz", "rx", "ry", "rz"};

// What the header states, from either format, with where it said it.
struct Header {
  std::string protocol, protocol_place;
  std::string length_unit, angle_unit;
  std::map<std::string, std::string> frames;
  nlohmann::json conditions = nlohmann::json::object();
  std::map<std::string, std::pair<std::vector<double>, std::string>> numbers;  // key -> values, place
};

struct Row {
  std::string place;
  std::map<std::string, double> values;
  std::set<std::string> empty;
};

std::vector<double> NumberList(std::string_view text, const std::string& place, const std::string& key) {
  std::string t(text);
  std::replace(t.begin(), t.end(), ',', ' ');
  std::istringstream in(t);
  std::vector<double> out;
  for (std::string w; in >> w;) {
    const auto v = ParseNumber(w);
    if (!v) Fail(place + ": " + key + ": \"" + w + "\" is not a finite number");
    out.push_back(*v);
  }
  return out;
}

void ParseHeaderLine(std::string_view line, const std::string& place, Header& h) {
  std::string_view t = TrimField(line.substr(1));
  const size_t colon = t.find(':');
  if (colon == std::string_view::npos) return;  // a comment
  const std::string key = AsciiLower(TrimField(t.substr(0, colon)));
  const std::string_view value = TrimField(t.substr(colon + 1));
  if (key == "protocol") {
    h.protocol = std::string(value), h.protocol_place = place;
  } else if (key == "units") {
    std::istringstream in{std::string(value)};
    for (std::string item; in >> item;) {
      const size_t eq = item.find('=');
      const std::string k = AsciiLower(item.substr(0, eq == std::string::npos ? 0 : eq));
      if (eq == std::string::npos || (k != "length" && k != "angle"))
        Fail(place + ": cannot read the units \"" + std::string(value) +
             "\": write them as \"units: length=mm angle=rad\"");
      (k == "length" ? h.length_unit : h.angle_unit) = item.substr(eq + 1);
    }
  } else if (key == "frames") {
    std::istringstream in{std::string(value)};
    for (std::string item; in >> item;) {
      const size_t eq = item.find('=');
      if (eq == std::string::npos || eq == 0 || eq + 1 == item.size())
        Fail(place + ": cannot read the frame \"" + item + "\": write role=name, e.g. robot=ur5_base");
      h.frames[AsciiLower(item.substr(0, eq))] = item.substr(eq + 1);
    }
  } else if (key.starts_with("condition.")) {
    h.conditions[key.substr(10)] = std::string(value);
  } else if (key.starts_with("t_") || key.starts_with("grid_")) {
    h.numbers[key] = {NumberList(value, place, key), place};
  }
}

std::vector<std::string> SplitCsv(std::string_view line) {
  std::vector<std::string> f(1);
  bool quoted = false;
  for (char c : line) {
    if (c == '"')
      quoted = !quoted;
    else if (c == ',' && !quoted)
      f.emplace_back();
    else
      f.back() += c;
  }
  return f;
}

double LengthScale(const Header& h, const std::string& source, const std::string& where) {
  if (h.length_unit.empty())
    Fail(source + ": no length unit stated: " + where + " (e.g. length=mm)");
  const auto mm = accuracy::MillimetresPer(h.length_unit);
  if (!mm) Fail(source + ": unknown length unit \"" + h.length_unit + "\" (known: nm, um, mm, cm, m, in)");
  return *mm;
}

double AngleScale(const Header& h, const std::string& source, const std::string& where) {
  if (h.angle_unit.empty()) Fail(source + ": no angle unit stated: " + where + " (e.g. angle=rad)");
  const std::string a = AsciiLower(h.angle_unit);
  if (a == "rad" || a == "radian" || a == "radians") return 1;
  if (a == "deg" || a == "degree" || a == "degrees") return M_PI / 180;
  Fail(source + ": unknown angle unit \"" + h.angle_unit + "\" (known: rad, deg)");
}

struct Scales {
  double mm = 1, rad = 1;
};

RigidTransform PoseOf(const std::vector<double>& v, const Scales& s) {
  return RigidTransform::FromRotationVector(Eigen::Vector3d(v[3], v[4], v[5]) * s.rad,
                                            Eigen::Vector3d(v[0], v[1], v[2]) * s.mm);
}

std::optional<RigidTransform> HeaderPose(const Header& h, const std::string& key, const Scales& s) {
  const auto it = h.numbers.find(AsciiLower(key));
  if (it == h.numbers.end()) return std::nullopt;
  if (it->second.first.size() != 6)
    Fail(it->second.second + ": " + key + " has " + std::to_string(it->second.first.size()) +
         " numbers: give 6, tx ty tz rx ry rz");
  return PoseOf(it->second.first, s);
}

class RowReader {
 public:
  RowReader(const Row& row, int sample) : row_(row), sample_(sample) {}
  double Get(const std::string& name) const {
    const auto it = row_.values.find(name);
    if (it != row_.values.end()) return it->second;
    if (row_.empty.count(name))
      Fail(row_.place + ": " + name + " is empty: the log has a gap at sample " + std::to_string(sample_) +
           " (no value recorded); remove the sample or mark it lost where the protocol allows");
    Fail(row_.place + ": no " + name + " value: every sample of this protocol needs one");
  }
  std::optional<double> Find(const std::string& name) const {
    const auto it = row_.values.find(name);
    if (it == row_.values.end()) return std::nullopt;
    return it->second;
  }
  std::vector<double> Group(const std::string& prefix, std::initializer_list<const char*> suffixes) const {
    std::vector<double> v;
    for (const char* s : suffixes) v.push_back(Get(prefix + s));
    return v;
  }
  RigidTransform Pose(const std::string& prefix, const Scales& s) const {
    std::vector<double> v;
    for (const char* suffix : kPoseSuffix) v.push_back(Get(prefix + "_" + suffix));
    return PoseOf(v, s);
  }
  const std::string& place() const { return row_.place; }

 private:
  const Row& row_;
  int sample_;
};

int AsInteger(double v, const std::string& place, const std::string& what) {
  if (v != std::floor(v) || std::abs(v) > 1e9) Fail(place + ": " + what + " " + std::to_string(v) + " is not an integer");
  return int(v);
}

ChainLog Assemble(const Header& h, const std::vector<Row>& rows, const std::string& source,
                  const std::string& where_units) {
  ChainLog log;
  log.source = source;
  if (h.protocol.empty())
    Fail(source + ": no protocol stated: " + where_units + " (robot-chain, pivot, stage-steps or grid)");
  const auto protocol = ParseChainProtocol(AsciiLower(h.protocol));
  if (!protocol)
    Fail(h.protocol_place + ": unknown protocol \"" + h.protocol + "\": robot-chain, pivot, stage-steps or grid");
  log.protocol = *protocol;
  const Scales s{LengthScale(h, source, where_units), AngleScale(h, source, where_units)};
  const std::vector<std::string> roles = FrameRoles(log.protocol);
  for (const auto& [role, name] : h.frames) {
    if (std::find(roles.begin(), roles.end(), role) == roles.end()) {
      std::string list;
      for (const std::string& r : roles) list += (list.empty() ? "" : ", ") + r;
      Fail(source + ": frame role \"" + role + "\" is not one of the " + std::string(ToString(log.protocol)) +
           " protocol's: " + list);
    }
    const bool identifier = std::isalpha((unsigned char)name[0]) &&
                            std::all_of(name.begin(), name.end(), [](char c) { return std::isalnum((unsigned char)c) || c == '_'; });
    if (!identifier)
      Fail(source + ": frame name \"" + name + "\" (" + role + "): use letters, digits and _ , starting with a letter");
    for (const auto& [other, other_name] : log.frames)
      if (other_name == name)
        Fail(source + ": frames " + other + " and " + role + " are both named \"" + name + "\": give each its own name");
    log.frames[role] = name;
  }
  log.conditions = h.conditions;
  if (rows.empty()) Fail(source + ": no samples: the log records one line per sample");
  log.T_wrist_marker_nominal = HeaderPose(h, "T_wrist_marker", s);
  if (log.protocol == ChainProtocol::kGrid) {
    const auto plate = HeaderPose(h, "T_camera_plate", s);
    if (!plate) Fail(source + ": the grid protocol needs the marker plane's pose T_camera_plate: " + where_units);
    log.T_camera_plate = *plate;
    const auto number = [&](const char* key, size_t n) -> std::optional<std::vector<double>> {
      const auto it = h.numbers.find(key);
      if (it == h.numbers.end()) return std::nullopt;
      if (it->second.first.size() != n)
        Fail(it->second.second + ": " + key + " takes " + std::to_string(n) + " number(s)");
      return it->second.first;
    };
    if (const auto v = number("grid_rows", 1)) log.layout.rows = AsInteger((*v)[0], source, "grid_rows");
    if (const auto v = number("grid_cols", 1)) log.layout.cols = AsInteger((*v)[0], source, "grid_cols");
    if (const auto v = number("grid_pitch", 1)) log.layout.pitch_mm = (*v)[0] * s.mm;
    if (const auto v = number("grid_origin", 3)) log.layout.origin = Eigen::Vector3d((*v)[0], (*v)[1], (*v)[2]) * s.mm;
  }
  int previous = 0;
  for (size_t i = 0; i < rows.size(); ++i) {
    const Row& row = rows[i];
    const auto sample_value = row.values.find("sample");
    if (sample_value == row.values.end()) Fail(row.place + ": no sample number: number the samples 0, 1, 2, ...");
    const int sample = AsInteger(sample_value->second, row.place, "sample");
    if (i > 0 && sample != previous + 1)
      Fail(row.place + ": sample " + std::to_string(sample) + " follows sample " + std::to_string(previous) +
           (sample > previous + 1 ? ": the log has a gap (" + std::to_string(sample - previous - 1) +
                                        " sample(s) missing); export the complete log"
                                  : ": sample numbers must increase by one"));
    previous = sample;
    const RowReader r(row, sample);
    const double time = r.Get("time_s");
    if (!log.time_s.empty() && time <= log.time_s.back())
      Fail(row.place + ": time_s " + std::to_string(time) + " does not follow the previous sample's " +
           std::to_string(log.time_s.back()) + ": times must increase");
    log.time_s.push_back(time);
    switch (log.protocol) {
      case ChainProtocol::kRobotChain: {
        RobotChainSample x;
        x.index = sample;
        x.time_s = time;
        x.T_robot_wrist = r.Pose("robot", s);
        x.T_image_marker = r.Pose("tracker", s);
        if (const auto j = r.Find("jump")) {
          if (*j != 0 && *j != 1) Fail(row.place + ": jump must be 0 or 1");
          x.jump = *j == 1;
        }
        if (const auto v = r.Find("visit")) x.visit = AsInteger(*v, row.place, "visit");
        log.robot.push_back(x);
        break;
      }
      case ChainProtocol::kPivot:
        log.pivot.push_back({sample, time, r.Pose("tracker", s)});
        break;
      case ChainProtocol::kStageSteps: {
        StageStepSample x;
        x.index = sample;
        x.stage_mm = r.Get("stage") * s.mm;
        const auto p = r.Group("needle_", {"px", "py", "pz"}), d = r.Group("needle_", {"dx", "dy", "dz"});
        x.needle_point = Eigen::Vector3d(p[0], p[1], p[2]) * s.mm;
        x.needle_direction = Eigen::Vector3d(d[0], d[1], d[2]);
        if (x.needle_direction.norm() == 0) Fail(row.place + ": the needle direction is zero");
        x.segmented = Eigen::Vector2d(r.Get("us_x"), r.Get("us_y")) * s.mm;
        log.stage.push_back(x);
        break;
      }
      case ChainProtocol::kGrid: {
        GridSample x;
        x.index = sample;
        x.row = AsInteger(r.Get("hole_row"), row.place, "hole_row");
        x.col = AsInteger(r.Get("hole_col"), row.place, "hole_col");
        const auto t = r.Group("tip_", {"x", "y", "z"});
        x.tip = Eigen::Vector3d(t[0], t[1], t[2]) * s.mm;
        log.grid.push_back(x);
        break;
      }
    }
  }
  return log;
}

std::string Num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.17g", v);
  return b;
}

std::vector<double> PoseNumbers(const RigidTransform& T) {
  const Eigen::Vector3d t = T.translation(), r = T.rotation_vector();
  return {t.x(), t.y(), t.z(), r.x(), r.y(), r.z()};
}

// The columns of a protocol and each sample's values, in column order.
struct Table {
  std::vector<std::string> columns;
  std::vector<std::vector<std::optional<double>>> rows;
};

std::vector<std::string> PoseColumns(const std::string& prefix) {
  std::vector<std::string> c;
  for (const char* s : kPoseSuffix) c.push_back(prefix + "_" + s);
  return c;
}

Table SampleTable(const ChainLog& log) {
  Table t;
  t.columns = {"sample", "time_s"};
  const auto add = [&](std::vector<std::string> c) { t.columns.insert(t.columns.end(), c.begin(), c.end()); };
  const auto pose = [](std::vector<std::optional<double>>& row, const RigidTransform& T) {
    for (double v : PoseNumbers(T)) row.push_back(v);
  };
  const auto start = [&](int index, double time) {
    t.rows.push_back({double(index), time});
    return &t.rows.back();
  };
  switch (log.protocol) {
    case ChainProtocol::kRobotChain:
      add(PoseColumns("robot")), add(PoseColumns("tracker")), add({"jump", "visit"});
      for (const RobotChainSample& s : log.robot) {
        auto* row = start(s.index, s.time_s);
        pose(*row, s.T_robot_wrist), pose(*row, s.T_image_marker);
        row->push_back(s.jump ? 1.0 : 0.0);
        row->push_back(s.visit >= 0 ? std::optional<double>(s.visit) : std::nullopt);
      }
      break;
    case ChainProtocol::kPivot:
      add(PoseColumns("tracker"));
      for (const PivotSample& s : log.pivot) pose(*start(s.index, s.time_s), s.T_tracker_needle);
      break;
    case ChainProtocol::kStageSteps:
      add({"stage", "needle_px", "needle_py", "needle_pz", "needle_dx", "needle_dy", "needle_dz", "us_x", "us_y"});
      for (size_t i = 0; i < log.stage.size(); ++i) {
        const StageStepSample& s = log.stage[i];
        auto* row = start(s.index, log.time_s[i]);
        for (double v : {s.stage_mm, s.needle_point.x(), s.needle_point.y(), s.needle_point.z(),
                         s.needle_direction.x(), s.needle_direction.y(), s.needle_direction.z(),
                         s.segmented.x(), s.segmented.y()})
          row->push_back(v);
      }
      break;
    case ChainProtocol::kGrid:
      add({"hole_row", "hole_col", "tip_x", "tip_y", "tip_z"});
      for (size_t i = 0; i < log.grid.size(); ++i) {
        const GridSample& s = log.grid[i];
        auto* row = start(s.index, log.time_s[i]);
        for (double v : {double(s.row), double(s.col), s.tip.x(), s.tip.y(), s.tip.z()}) row->push_back(v);
      }
      break;
  }
  return t;
}

}  // namespace

std::string_view ToString(ChainProtocol p) {
  switch (p) {
    case ChainProtocol::kRobotChain: return "robot-chain";
    case ChainProtocol::kPivot: return "pivot";
    case ChainProtocol::kStageSteps: return "stage-steps";
    case ChainProtocol::kGrid: return "grid";
  }
  return "?";
}

std::optional<ChainProtocol> ParseChainProtocol(std::string_view text) {
  for (ChainProtocol p : {ChainProtocol::kRobotChain, ChainProtocol::kPivot, ChainProtocol::kStageSteps,
                          ChainProtocol::kGrid})
    if (text == ToString(p)) return p;
  return std::nullopt;
}

std::vector<std::string> FrameRoles(ChainProtocol p) {
  switch (p) {
    case ChainProtocol::kRobotChain: return {"robot", "wrist", "image", "marker"};
    case ChainProtocol::kPivot: return {"tracker", "needle"};
    case ChainProtocol::kStageSteps: return {"image"};
    case ChainProtocol::kGrid: return {"camera", "plate"};
  }
  return {};
}

ChainLog ParseChainLogCsv(std::string_view text, const std::string& source) {
  Header h;
  std::vector<std::string> columns;
  std::string columns_place;
  std::vector<Row> rows;
  size_t number = 0;
  for (size_t start = 0; start < text.size();) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++number;
    if (number == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    const std::string place = source + ": line " + std::to_string(number);
    const std::string_view t = TrimField(line);
    if (t.empty()) continue;
    if (t[0] == '#') {
      if (columns.empty()) ParseHeaderLine(t, place, h);
      continue;
    }
    const std::vector<std::string> fields = SplitCsv(t);
    if (columns.empty()) {
      for (const std::string& f : fields) columns.push_back(AsciiLower(TrimField(f)));
      columns_place = place;
      if (std::find(columns.begin(), columns.end(), "sample") == columns.end())
        Fail(place + ": the column names have no \"sample\" column (expected e.g. \"sample,time_s,...\")");
      continue;
    }
    if (fields.size() != columns.size())
      Fail(place + ": " + std::to_string(fields.size()) + " fields where the column names at " + columns_place +
           " have " + std::to_string(columns.size()) + ": complete or remove the line");
    Row row{place, {}, {}};
    for (size_t i = 0; i < fields.size(); ++i) {
      const std::string_view f = TrimField(fields[i]);
      if (f.empty()) {
        row.empty.insert(columns[i]);
        continue;
      }
      const auto v = ParseNumber(f);
      if (!v) Fail(place + ": " + columns[i] + " \"" + std::string(f) + "\" is not a finite number");
      row.values[columns[i]] = *v;
    }
    rows.push_back(std::move(row));
  }
  if (columns.empty()) Fail(source + ": no line names the columns (e.g. \"sample,time_s,...\")");
  return Assemble(h, rows, source, "add a header line \"# units: length=mm angle=rad\" and \"# protocol: ...\"");
}

ChainLog ParseChainLogJson(const nlohmann::json& json, const std::string& source) {
  const JsonNode root(json, source);
  if (const auto f = root.Find("format"); f && f->String() != kFormat)
    f->FailExpected(std::string("\"") + kFormat + "\"");
  if (const auto v = root.Find("version"); v && v->Integer() != 1)
    v->Fail("version " + std::to_string(v->Integer()) + " is newer than this calbench reads (1)");
  Header h;
  if (const auto p = root.Find("protocol")) h.protocol = p->NonEmptyString(), h.protocol_place = source + ": /protocol";
  if (const auto u = root.Find("units")) {
    if (const auto l = u->Find("length")) h.length_unit = l->NonEmptyString();
    if (const auto a = u->Find("angle")) h.angle_unit = a->NonEmptyString();
  }
  if (const auto fr = root.Find("frames")) {
    fr->RequireObject();
    for (const auto& [role, name] : fr->value().items()) h.frames[AsciiLower(role)] = fr->At(role).NonEmptyString();
  }
  if (const auto c = root.Find("conditions")) {
    c->RequireObject();
    h.conditions = c->value();
  }
  const auto numbers = [&](const JsonNode& n, const std::string& key) {
    std::vector<double> v;
    for (size_t i = 0; i < n.ArraySize(); ++i) v.push_back(n.At(i).Number());
    h.numbers[AsciiLower(key)] = {v, source + ": " + n.pointer()};
  };
  for (const char* key : {"T_wrist_marker", "T_camera_plate"})
    if (const auto p = root.Find(key)) numbers(*p, key);
  if (const auto g = root.Find("grid")) {
    for (const char* key : {"rows", "cols", "pitch"})
      if (const auto n = g->Find(key)) h.numbers[std::string("grid_") + key] = {{n->Number()}, source + ": " + n->pointer()};
    if (const auto o = g->Find("origin")) numbers(*o, "grid_origin");
  }
  const JsonNode list = root.At("samples");
  std::vector<Row> rows;
  for (size_t i = 0; i < list.ArraySize(); ++i) {
    const JsonNode s = list.At(i);
    s.RequireObject();
    Row row{source + ": " + s.pointer(), {}, {}};
    for (const auto& [key, value] : s.value().items()) {
      const JsonNode n = s.At(key);
      if (value.is_null())
        row.empty.insert(AsciiLower(key));
      else if (value.is_boolean())
        row.values[AsciiLower(key)] = n.Bool() ? 1 : 0;
      else
        row.values[AsciiLower(key)] = n.Number();
    }
    rows.push_back(std::move(row));
  }
  return Assemble(h, rows, source, "add \"protocol\" and \"units\": {\"length\": \"mm\", \"angle\": \"rad\"}");
}

ChainLog ReadChainLog(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::string text;
  try {
    text = ReadBoundedFile(name, kMaxLogBytes, "larger than 256 MiB: not a chain log");
  } catch (const DocumentError& e) {
    Fail(e.what());
  }
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{') return ParseChainLogJson(ParseJsonText(text, name), name);
  return ParseChainLogCsv(text, name);
}

std::string ChainLogCsv(const ChainLog& log) {
  std::ostringstream out;
  out << "# calbench chain log\n# protocol: " << ToString(log.protocol) << "\n# units: length=mm angle=rad\n# frames:";
  for (const std::string& role : FrameRoles(log.protocol)) out << " " << role << "=" << log.frame(role);
  out << "\n";
  const auto pose = [&](const char* key, const RigidTransform& T) {
    out << "# " << key << ":";
    for (double v : PoseNumbers(T)) out << " " << Num(v);
    out << "\n";
  };
  if (log.T_wrist_marker_nominal) pose("T_wrist_marker", *log.T_wrist_marker_nominal);
  if (log.protocol == ChainProtocol::kGrid) {
    pose("T_camera_plate", log.T_camera_plate);
    out << "# grid_rows: " << log.layout.rows << "\n# grid_cols: " << log.layout.cols
        << "\n# grid_pitch: " << Num(log.layout.pitch_mm) << "\n# grid_origin: " << Num(log.layout.origin.x())
        << " " << Num(log.layout.origin.y()) << " " << Num(log.layout.origin.z()) << "\n";
  }
  for (const auto& [key, value] : log.conditions.items())
    out << "# condition." << key << ": " << (value.is_string() ? value.get<std::string>() : value.dump()) << "\n";
  const Table t = SampleTable(log);
  for (size_t i = 0; i < t.columns.size(); ++i) out << (i ? "," : "") << t.columns[i];
  out << "\n";
  for (const auto& row : t.rows) {
    for (size_t i = 0; i < row.size(); ++i) out << (i ? "," : "") << (row[i] ? Num(*row[i]) : "");
    out << "\n";
  }
  return out.str();
}

nlohmann::json ChainLogJson(const ChainLog& log) {
  nlohmann::json j = {{"format", kFormat},
                      {"version", 1},
                      {"protocol", ToString(log.protocol)},
                      {"units", {{"length", "mm"}, {"angle", "rad"}}},
                      {"frames", nlohmann::json::object()},
                      {"conditions", log.conditions}};
  for (const std::string& role : FrameRoles(log.protocol)) j["frames"][role] = log.frame(role);
  if (log.T_wrist_marker_nominal) j["T_wrist_marker"] = PoseNumbers(*log.T_wrist_marker_nominal);
  if (log.protocol == ChainProtocol::kGrid) {
    j["T_camera_plate"] = PoseNumbers(log.T_camera_plate);
    j["grid"] = {{"rows", log.layout.rows},
                 {"cols", log.layout.cols},
                 {"pitch", log.layout.pitch_mm},
                 {"origin", {log.layout.origin.x(), log.layout.origin.y(), log.layout.origin.z()}}};
  }
  const Table t = SampleTable(log);
  nlohmann::json samples = nlohmann::json::array();
  for (const auto& row : t.rows) {
    nlohmann::json s = nlohmann::json::object();
    for (size_t i = 0; i < row.size(); ++i) {
      if (!row[i]) continue;
      static const std::set<std::string> integers = {"sample", "jump", "visit", "hole_row", "hole_col"};
      if (integers.count(t.columns[i]))
        s[t.columns[i]] = static_cast<long long>(*row[i]);
      else
        s[t.columns[i]] = *row[i];
    }
    samples.push_back(std::move(s));
  }
  j["samples"] = std::move(samples);
  return j;
}

}  // namespace calbench::chain
