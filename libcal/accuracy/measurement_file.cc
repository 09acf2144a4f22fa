#include "libcal/accuracy/measurement_file.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include "libcal/io/document_error.h"
#include "libcal/io/text_fields.h"

namespace calbench::accuracy {
namespace {

// Anything bigger is not an interferometer export (a 1000-target, 100-run
// test is ~6 MB).
constexpr std::uintmax_t kMaxFileBytes = 64u << 20;

[[noreturn]] void Fail(const std::string& message) { throw MeasurementFileError(message); }

// Words separated by single spaces ("Target_Position" -> "target position").
std::string Words(std::string_view s) {
  std::string out;
  for (char c : AsciiLower(TrimField(s))) {
    const bool sep = c == '_' || c == '-' || c == ' ' || c == '.';
    if (sep && (out.empty() || out.back() == ' ')) continue;
    out += sep ? ' ' : c;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

// One measurement, with where it was written ("f.csv: line 7").
struct Record {
  double target = 0;
  std::string run;
  bool up = true;
  double deviation = 0;
  std::string place;
};

struct Units {
  std::string position, deviation;
  std::string position_place, deviation_place;  // where each was stated
};

std::optional<bool> ParseDirection(std::string_view text) {
  static const std::set<std::string> up = {"+",       "+1",         "1",   "up",
                                           "forward", "forwards",   "fwd", "positive",
                                           "pos",     "increasing", "inc", "\u2191"};
  static const std::set<std::string> down = {"-",    "-1",         "down",    "backward", "backwards",
                                             "back", "bwd",        "reverse", "rev",      "negative",
                                             "neg",  "decreasing", "dec",     "\u2193"};
  const std::string t = AsciiLower(TrimField(text));
  if (up.count(t)) return true;
  if (down.count(t)) return false;
  return std::nullopt;
}

const char* kDirectionWords = "+ or -, up or down, forward or backward, 1 or -1";

// A finite number; decimal_comma accepts "1,25" for 1.25.
std::optional<double> ParseNumber(std::string_view text, bool decimal_comma) {
  std::string t(TrimField(text));
  if (decimal_comma && t.find('.') == std::string::npos && std::count(t.begin(), t.end(), ',') == 1)
    std::replace(t.begin(), t.end(), ',', '.');
  if (!t.empty() && t[0] == '+') t.erase(0, 1);
  double v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (t.empty() || ec != std::errc() || end != t.data() + t.size() || !std::isfinite(v))
    return std::nullopt;
  return v;
}

// A run label: integers compare by value ("01" is run 1).
std::string RunLabel(std::string_view text) {
  const std::string t(TrimField(text));
  long long v = 0;
  const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v);
  if (!t.empty() && ec == std::errc() && end == t.data() + t.size()) return std::to_string(v);
  return t;
}

const char* kUnitWords = "nm, um (µm, micron), mm, cm, m, in (inch), mil (thou)";

std::string CheckedUnit(std::string_view unit, const std::string& place, const char* what) {
  const std::string u(TrimField(unit));
  if (!MillimetresPer(u))
    Fail(place + ": unknown " + what + " unit \"" + u + "\" (known: " + kUnitWords + ")");
  return u;
}

// Records a unit statement; a second, different statement is refused.
void StateUnit(std::string& unit, std::string& unit_place, const std::string& value,
               const std::string& place, const char* what) {
  if (!unit.empty() && *MillimetresPer(unit) != *MillimetresPer(value))
    Fail(place + ": the " + std::string(what) + " unit " + value + " contradicts " + unit +
         " stated at " + unit_place + ": state one unit");
  if (unit.empty()) unit = value, unit_place = place;
}

// "position=mm deviation=um", "position: mm, deviation: um" or "mm" (both).
void ParseUnitsStatement(std::string_view text, const std::string& place, Units& units) {
  // "position : mm, deviation = um" -> items "position=mm" "deviation=um".
  std::string t;
  for (char c : text) {
    if (c == ':') c = '=';
    if (c == ',' || c == ';' || c == '\t') c = ' ';
    if (c == ' ' && !t.empty() && t.back() == '=') continue;
    if (c == '=')
      while (!t.empty() && t.back() == ' ') t.pop_back();
    t += c;
  }
  std::istringstream words(t);
  std::vector<std::string> pairs;
  for (std::string w; words >> w;) pairs.push_back(w);
  if (pairs.size() == 1 && pairs[0].find('=') == std::string::npos) {
    const std::string u = CheckedUnit(pairs[0], place, "length");
    StateUnit(units.position, units.position_place, u, place, "position");
    StateUnit(units.deviation, units.deviation_place, u, place, "deviation");
    return;
  }
  for (const std::string& p : pairs) {
    const size_t eq = p.find('=');
    const std::string key = eq == std::string::npos ? p : Words(p.substr(0, eq));
    static const std::set<std::string> position = {"position", "target", "positions", "targets",
                                                   "length"};
    static const std::set<std::string> deviation = {"deviation", "deviations", "error", "errors"};
    if (eq == std::string::npos || (!position.count(key) && !deviation.count(key)))
      Fail(place + ": cannot read the units statement \"" + std::string(TrimField(text)) +
           "\": write it as \"units: position=mm deviation=um\" (or \"units: mm\" for both)");
    const bool is_position = position.count(key) > 0;
    const std::string u = CheckedUnit(p.substr(eq + 1), place, is_position ? "position" : "deviation");
    if (is_position)
      StateUnit(units.position, units.position_place, u, place, "position");
    else
      StateUnit(units.deviation, units.deviation_place, u, place, "deviation");
  }
}

// A header line "key: value" (or key=value, key,value, key;value): units
// and axis statements are read, everything else in the header is ignored.
void ParseHeaderLine(std::string_view line, const std::string& place, Units& units, std::string& axis) {
  std::string_view t = TrimField(line);
  if (!t.empty() && t[0] == '#') t = TrimField(t.substr(1));
  const size_t colon = t.find_first_of(":=,;\t");
  if (colon == std::string_view::npos) return;
  const std::string key = Words(t.substr(0, colon));
  const std::string_view value = TrimField(t.substr(colon + 1));
  if (key == "units" || key == "unit") ParseUnitsStatement(value, place, units);
  if ((key == "axis" || key == "axis name") && axis.empty()) axis = std::string(value);
}

enum Role { kTarget, kRun, kDirection, kDeviation, kRoles };
const std::array<const char*, kRoles> kRoleNames = {"target", "run", "direction", "deviation"};

std::optional<Role> RoleOf(const std::string& words) {
  static const std::map<std::string, Role> roles = {{"target", kTarget},
                                                    {"target position", kTarget},
                                                    {"position", kTarget},
                                                    {"nominal", kTarget},
                                                    {"nominal position", kTarget},
                                                    {"target pos", kTarget},
                                                    {"run", kRun},
                                                    {"cycle", kRun},
                                                    {"run number", kRun},
                                                    {"run no", kRun},
                                                    {"cycle number", kRun},
                                                    {"run index", kRun},
                                                    {"direction", kDirection},
                                                    {"dir", kDirection},
                                                    {"approach", kDirection},
                                                    {"approach direction", kDirection},
                                                    {"deviation", kDeviation},
                                                    {"error", kDeviation},
                                                    {"positional deviation", kDeviation},
                                                    {"position error", kDeviation},
                                                    {"positioning error", kDeviation},
                                                    {"dev", kDeviation}};
  const auto it = roles.find(words);
  if (it == roles.end()) return std::nullopt;
  return it->second;
}

// A column name split into its role and attached unit: "deviation (um)",
// "error [µm]", "position/mm", "target_mm", "Deviation um".
struct Column {
  std::optional<Role> role;
  std::string unit;
};

Column ParseColumnName(std::string_view name) {
  std::string n(TrimField(name));
  std::string unit;
  if (!n.empty() && (n.back() == ')' || n.back() == ']')) {
    const size_t open = n.find_last_of(n.back() == ')' ? '(' : '[');
    if (open != std::string::npos) {
      unit = std::string(TrimField(std::string_view(n).substr(open + 1, n.size() - open - 2)));
      n = n.substr(0, open);
    }
  } else if (const size_t slash = n.rfind('/'); slash != std::string::npos) {
    unit = std::string(TrimField(std::string_view(n).substr(slash + 1)));
    n = n.substr(0, slash);
  } else if (const size_t sep = n.find_last_of("_ ");
             sep != std::string::npos && MillimetresPer(n.substr(sep + 1))) {
    unit = n.substr(sep + 1);
    n = n.substr(0, sep);
  }
  return {RoleOf(Words(n)), unit};
}

// Splits one line at sep; double quotes protect a separator inside a field.
std::vector<std::string> SplitFields(std::string_view line, char sep) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (char c : line) {
    if (c == '"')
      quoted = !quoted;
    else if (c == sep && !quoted)
      fields.emplace_back();
    else
      fields.back() += c;
  }
  return fields;
}

struct Layout {
  char sep = ',';
  std::array<int, kRoles> column{};
  size_t fields = 0;
  std::string place;
};

// The column-name line: the separator that gives all four roles.
std::optional<Layout> FindLayout(std::string_view line, const std::string& place, Units& units) {
  for (char sep : {'\t', ';', ','}) {
    const std::vector<std::string> fields = SplitFields(line, sep);
    Layout l{sep, {-1, -1, -1, -1}, fields.size(), place};
    std::array<std::string, kRoles> unit;
    for (size_t i = 0; i < fields.size(); ++i) {
      const Column c = ParseColumnName(fields[i]);
      if (!c.role) continue;
      if (l.column[*c.role] >= 0)
        Fail(place + ": two " + kRoleNames[*c.role] + " columns (" +
             std::to_string(l.column[*c.role] + 1) + " and " + std::to_string(i + 1) +
             "): rename or remove one");
      l.column[*c.role] = int(i);
      unit[*c.role] = c.unit;
    }
    if (std::count(l.column.begin(), l.column.end(), -1) > 0) continue;
    if (!unit[kRun].empty() || !unit[kDirection].empty())
      Fail(place + ": the run and direction columns take no unit");
    const std::string col = place + " (column name)";
    if (!unit[kTarget].empty())
      StateUnit(units.position, units.position_place, CheckedUnit(unit[kTarget], col, "position"), col,
                "position");
    if (!unit[kDeviation].empty())
      StateUnit(units.deviation, units.deviation_place, CheckedUnit(unit[kDeviation], col, "deviation"),
                col, "deviation");
    return l;
  }
  return std::nullopt;
}

Record ParseRow(std::string_view line, const Layout& l, const std::string& place) {
  const std::vector<std::string> f = SplitFields(line, l.sep);
  if (f.size() < l.fields)
    Fail(place + ": " + std::to_string(f.size()) + " fields where the column names at " + l.place +
         " have " + std::to_string(l.fields) + ": complete or remove the line");
  const bool decimal_comma = l.sep != ',';
  const auto number = [&](Role r) {
    const std::string& text = f[l.column[r]];
    const auto v = ParseNumber(text, decimal_comma);
    if (!v)
      Fail(place + ": " + kRoleNames[r] + " \"" + std::string(TrimField(text)) +
           "\" is not a finite number: correct or remove the line");
    return *v;
  };
  Record r;
  r.place = place;
  r.target = number(kTarget);
  r.deviation = number(kDeviation);
  r.run = RunLabel(f[l.column[kRun]]);
  if (r.run.empty()) Fail(place + ": the run is empty: give each line its run number");
  const auto up = ParseDirection(f[l.column[kDirection]]);
  if (!up)
    Fail(place + ": direction \"" + std::string(TrimField(f[l.column[kDirection]])) + "\" is not one of " +
         kDirectionWords);
  r.up = *up;
  return r;
}

std::string Num(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// The records as an ISO 230-2 data set: complete, each measurement once,
// the standard's minimum of runs and targets.
Iso230Measurements Assemble(const std::vector<Record>& records, const Units& units,
                            const std::string& source, const std::string& axis,
                            const std::string& where_units) {
  if (records.empty()) Fail(source + ": no measurements: give one per target, run and direction");
  const auto missing_unit = [&](const char* what, const char* example) {
    Fail(source + ": no unit stated for the " + std::string(what) + ": " + where_units + " (e.g. " +
         example + ")");
  };
  if (units.position.empty()) missing_unit("target positions", "position=mm");
  if (units.deviation.empty()) missing_unit("deviations", "deviation=um");
  // target -> (run, up) -> record
  std::map<double, std::map<std::pair<std::string, bool>, const Record*>> cells;
  std::set<std::string> run_set;
  for (const Record& r : records) {
    auto [it, fresh] = cells[r.target].emplace(std::make_pair(r.run, r.up), &r);
    if (!fresh)
      Fail(r.place + ": target " + Num(r.target) + ", run " + r.run + ", " + (r.up ? "up" : "down") +
           " is measured twice (also " + it->second->place + "): keep one");
    run_set.insert(r.run);
  }
  std::vector<std::string> runs(run_set.begin(), run_set.end());
  std::sort(runs.begin(), runs.end(), [](const std::string& a, const std::string& b) {
    const auto x = ParseNumber(a, false), y = ParseNumber(b, false);
    if (x && y) return *x < *y;
    return x ? true : y ? false : a < b;
  });
  for (const auto& [target, cell] : cells)
    for (const std::string& run : runs)
      for (bool up : {true, false})
        if (!cell.count({run, up}))
          Fail(source + ": target " + Num(target) + " " + units.position + " (" +
               cell.begin()->second->place + ") has no " + (up ? "up" : "down") +
               " measurement in run " + run +
               ": ISO 230-2 needs every target in both directions "
               "in every run; add it, or remove the run or the target everywhere");
  const double mm = *MillimetresPer(units.position), dmm = *MillimetresPer(units.deviation);
  const double travel_mm = (cells.rbegin()->first - cells.begin()->first) * mm;
  if (const std::string why = Iso230Shortfall(int(runs.size()), int(cells.size()), travel_mm);
      !why.empty())
    Fail(source + ": " + why);
  Iso230Measurements out{source, axis, units.position, units.deviation, runs, {}};
  for (const auto& [target, cell] : cells) {
    TargetDeviations d;
    d.target = target * mm;
    for (const std::string& run : runs) {
      d.up.push_back(cell.at({run, true})->deviation * dmm);
      d.down.push_back(cell.at({run, false})->deviation * dmm);
    }
    out.data.push_back(std::move(d));
  }
  return out;
}

// Windows tools often export UTF-16 (little-endian, with a byte-order
// mark): re-encoded as UTF-8 so the rest reads it like any other file.
std::string Utf8FromUtf16Le(std::string_view bytes) {
  std::string out;
  for (size_t i = 2; i + 1 < bytes.size(); i += 2) {
    const unsigned u = (unsigned char)bytes[i] | unsigned((unsigned char)bytes[i + 1]) << 8;
    if (u < 0x80) {
      out += char(u);
    } else if (u < 0x800) {
      out += char(0xC0 | u >> 6), out += char(0x80 | (u & 0x3F));
    } else {
      out += char(0xE0 | u >> 12), out += char(0x80 | (u >> 6 & 0x3F)), out += char(0x80 | (u & 0x3F));
    }
  }
  return out;
}

}  // namespace

std::string Iso230Shortfall(int n, int m, double travel_mm) {
  if (n < kIso230MinRuns)
    return std::to_string(n) + " runs; ISO 230-2's test approaches each target " +
           std::to_string(kIso230MinRuns) + " times in each direction: measure " +
           std::to_string(kIso230MinRuns - n) + " more run(s)";
  const int needed = travel_mm <= 2000
                         ? std::max(kIso230MinTargets, int(std::ceil(5 * travel_mm / 1000 - 1e-9)))
                         : kIso230MinTargets;
  if (m < needed)
    return std::to_string(m) + " targets over " + Num(travel_mm) +
           " mm of travel; ISO 230-2 asks for at least " + std::to_string(needed) +
           " (5 per metre, at least 5): measure more targets";
  return "";
}

std::optional<double> MillimetresPer(std::string_view unit) {
  static const std::map<std::string, double> mm = {
      {"nm", 1e-6},      {"um", 1e-3},     {"\u00b5m", 1e-3}, {"\u03bcm", 1e-3}, {"micron", 1e-3},
      {"microns", 1e-3}, {"mm", 1},        {"cm", 10},        {"m", 1000},       {"in", 25.4},
      {"inch", 25.4},    {"inches", 25.4}, {"mil", 0.0254},   {"thou", 0.0254}};
  const std::string u(TrimField(unit));
  // Only ASCII letters are lower-cased, so "µm"/"μm" match as written.
  auto it = mm.find(AsciiLower(u));
  if (it == mm.end()) return std::nullopt;
  return it->second;
}

Iso230Measurements ParseIso230Csv(std::string_view text, const std::string& source) {
  Units units;
  std::string axis;
  std::optional<Layout> layout;
  std::vector<Record> records;
  size_t number = 0;
  for (size_t start = 0; start < text.size();) {
    size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    start = end + 1;
    ++number;
    if (number == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);  // UTF-8 BOM
    const std::string place = source + ": line " + std::to_string(number);
    const std::string_view t = TrimField(line);
    if (t.empty()) continue;
    if (t[0] == '#' || !layout) {
      ParseHeaderLine(t, place, units, axis);
      if (t[0] != '#' && !layout) layout = FindLayout(line, place, units);
      continue;
    }
    records.push_back(ParseRow(line, *layout, place));
  }
  if (!layout)
    Fail(source +
         ": no line names the columns target, run, direction and deviation (e.g. "
         "\"target_mm,run,direction,deviation_um\"; separators , ; or tab)");
  if (records.empty())
    Fail(layout->place +
         ": no measurement follows these column names: export one line per "
         "target, run and direction");
  return Assemble(records, units, source, axis,
                  "add a header line \"# units: position=mm deviation=um\" or name the columns "
                  "with their unit (target_mm, deviation_um)");
}

Iso230Measurements ParseIso230Json(const nlohmann::json& json, const std::string& source) {
  const JsonNode root(json, source);
  Units units;
  if (const auto u = root.Find("units")) {
    if (const auto p = u->Find("position"))
      units.position = CheckedUnit(p->NonEmptyString(), source + ": /units/position", "position");
    if (const auto d = u->Find("deviation"))
      units.deviation = CheckedUnit(d->NonEmptyString(), source + ": /units/deviation", "deviation");
  }
  std::string axis;
  if (const auto a = root.Find("axis")) axis = a->String();
  const JsonNode list = root.At("measurements");
  std::vector<Record> records;
  for (size_t i = 0; i < list.ArraySize(); ++i) {
    const JsonNode m = list.At(i);
    Record r;
    r.place = source + ": " + m.pointer();
    r.target = m.At("target").Number();
    r.deviation = m.At("deviation").Number();
    const JsonNode run = m.At("run");
    if (run.value().is_number_integer())
      r.run = std::to_string(run.Integer());
    else
      r.run = RunLabel(run.NonEmptyString());
    const JsonNode dir = m.At("direction");
    const auto up =
        ParseDirection(dir.value().is_number_integer() ? std::to_string(dir.Integer()) : dir.String());
    if (!up) dir.FailExpected(std::string("a direction: ") + kDirectionWords);
    r.up = *up;
    records.push_back(std::move(r));
  }
  return Assemble(records, units, source, axis,
                  "add \"units\": {\"position\": \"mm\", \"deviation\": \"um\"}");
}

Iso230Measurements ReadIso230Measurements(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec))
    Fail(name + ": " + (std::filesystem::exists(file, ec) ? "not a regular file" : "no such file") +
         ": give the interferometer export (CSV or JSON)");
  if (std::filesystem::file_size(file, ec) > kMaxFileBytes)
    Fail(name + ": larger than 64 MiB: not an interferometer export");
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  if (!in) Fail(name + ": cannot be read");
  std::string text = s.str();
  if (text.starts_with("\xFF\xFE")) text = Utf8FromUtf16Le(text);
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{')
    return ParseIso230Json(ParseJsonText(text, name), name);
  return ParseIso230Csv(text, name);
}

}  // namespace calbench::accuracy
