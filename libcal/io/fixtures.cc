#include "libcal/io/fixtures.h"

#include <algorithm>
#include <array>
#include <map>
#include <set>
#include <stdexcept>

#include "libcal/io/document_error.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::json;

// The members every fixture has; each kind adds its own.
constexpr std::array<std::string_view, 5> kCommonMembers = {"id", "kind", "units", "description",
                                                            "notes"};

void CheckFixtureMembers(const JsonNode& root, const std::set<std::string>& specific) {
  root.RequireObject();
  for (const auto& [key, value] : root.value().items()) {
    const bool common =
        std::find(kCommonMembers.begin(), kCommonMembers.end(), key) != kCommonMembers.end();
    if (common || specific.contains(key)) continue;
    std::string allowed;
    for (std::string_view k : kCommonMembers) allowed += (allowed.empty() ? "" : ", ") + std::string(k);
    for (const auto& k : specific) allowed += ", " + k;
    root.At(key).Fail("unexpected member \"" + key + "\" (a typo?); allowed: " + allowed);
  }
}

// id must match the file name so that ResolveFixture(id) finds this file
// and a copied-and-edited file cannot masquerade as another fixture.
void CheckCommon(const JsonNode& root, const fs::path& file) {
  const JsonNode id = root.At("id");
  if (id.NonEmptyString() != file.stem().string()) {
    id.FailExpected("the file name without .json, \"" + file.stem().string() + "\"");
  }
  const JsonNode units = root.At("units");
  units.RequireObject();
  if (units.At("length").String() != "mm") units.At("length").FailExpected("\"mm\"");
  if (units.value().size() != 1) units.FailExpected("exactly {\"length\": \"mm\"}");
  root.At("description").NonEmptyString();
  if (auto notes = root.Find("notes")) notes->String();
}

std::string Kind(const JsonNode& root) { return root.At("kind").String(); }

void RequireKind(const JsonNode& root, std::string_view expected) {
  if (Kind(root) != expected) root.At("kind").FailExpected("\"" + std::string(expected) + "\"");
}

// Plausible ranges of every physical number in a fixture (see fixtures.h).
// Wide enough for any real target or mirror, narrow enough that a typo, a
// unit slip (m for mm) or a corrupt value is refused here, by file and JSON
// Pointer, instead of failing later and obscurely in a solver.
struct Range {
  double lo, hi;
  const char* what;
};
constexpr Range kSquareSize = {0.1, 1000, "a square size in mm"};
constexpr Range kTagSize = {0.1, 1000, "a tag size in mm"};
constexpr Range kTagSpacing = {0, 10, "a tag spacing (gap / tag size)"};
constexpr Range kMargin = {0, 1000, "a margin in mm"};
constexpr Range kTargetThickness = {0, 100, "a target thickness in mm"};
constexpr Range kGlassThickness = {0.1, 20, "a mirror glass thickness in mm"};
// Optical glasses are 1.4 .. 2.0; outside that it is a typo or a unit slip.
constexpr Range kRefractiveIndex = {1.3, 2.5, "a refractive index of glass"};
constexpr Range kBoardThickness = {0, 20, "a board + adhesive thickness in mm"};
// A 1-sigma tolerance: non-negative, well below the dimension itself.
constexpr Range kLengthTolerance = {0, 5, "a 1-sigma tolerance of 0 .. 5 mm"};
constexpr Range kIndexTolerance = {0, 0.2, "a 1-sigma tolerance of 0 .. 0.2 (refractive index)"};
constexpr int kMaxInnerCorners = 200;  // per side of a chessboard
constexpr int kMaxTags = 100;          // per side of an aprilgrid

double Read(const JsonNode& node, const Range& range) { return node.NumberIn(range.lo, range.hi, range.what); }

std::optional<double> ReadOptional(const JsonNode& root, std::string_view key, const Range& range) {
  if (auto node = root.Find(key)) return Read(*node, range);
  return std::nullopt;
}

// "tolerance_1sigma": {member: sigma}, only for the listed members.
std::map<std::string, double> ReadTolerances(const JsonNode& root,
                                             const std::map<std::string, Range>& allowed) {
  std::map<std::string, double> out;
  const auto node = root.Find("tolerance_1sigma");
  if (!node) return out;
  node->RequireObject();
  for (const auto& [key, value] : node->value().items()) {
    const auto range = allowed.find(key);
    if (range == allowed.end()) {
      std::string names;
      for (const auto& [name, r] : allowed) names += (names.empty() ? "" : ", ") + name;
      node->At(key).Fail("no tolerance can be stated for \"" + key + "\" here; allowed: " + names);
    }
    out[key] = Read(node->At(key), range->second);
  }
  return out;
}

double ToleranceOf(const std::map<std::string, double>& tolerances, const std::string& key) {
  const auto it = tolerances.find(key);
  return it == tolerances.end() ? 0 : it->second;
}

// The AprilTag families of libapriltag and how many codes each has, so
// that a grid's tag ids can be checked against its family.
constexpr std::array<std::pair<std::string_view, int>, 8> kTagFamilies = {{
    {"tag16h5", 30}, {"tag25h9", 35}, {"tag36h11", 587}, {"tagCircle21h7", 38},
    {"tagCircle49h12", 65535}, {"tagCustom48h12", 42211}, {"tagStandard41h12", 2115},
    {"tagStandard52h13", 48714}}};

// A {"cols": c, "rows": r} pair of integers in [lo, hi].
std::array<int, 2> ReadColsRows(const JsonNode& node, int lo, int hi, const std::string& what) {
  node.RequireObject();
  if (node.value().size() != 2) node.FailExpected("exactly {\"cols\": <int>, \"rows\": <int>}");
  return {node.At("cols").IntIn(lo, hi, what), node.At("rows").IntIn(lo, hi, what)};
}

Chessboard ChessboardFrom(const JsonNode& root, const fs::path& file) {
  // Kind first: loading the wrong file type must say so, not complain
  // about the other type's members.
  RequireKind(root, "chessboard");
  CheckFixtureMembers(root, {"inner_corners", "squares", "square_size", "margin", "thickness", "symmetric",
                      "tolerance_1sigma"});
  CheckCommon(root, file);
  Chessboard b;
  b.id = root.At("id").String();
  b.description = root.At("description").String();
  // A detector needs at least a 2 x 2 grid of inner corners.
  const auto [cols, rows] =
      ReadColsRows(root.At("inner_corners"), 2, kMaxInnerCorners, "a count of inner corners");
  b.inner_cols = cols;
  b.inner_rows = rows;
  // "squares" is redundant on purpose: the file then states both counts and
  // nobody has to remember which one "10x7" meant. They must agree.
  const JsonNode squares = root.At("squares");
  const auto [square_cols, square_rows] =
      ReadColsRows(squares, 3, kMaxInnerCorners + 1, "a count of squares");
  if (square_cols != cols + 1) squares.At("cols").FailExpected(std::to_string(cols + 1) + " (inner corners + 1)");
  if (square_rows != rows + 1) squares.At("rows").FailExpected(std::to_string(rows + 1) + " (inner corners + 1)");
  b.square_size = Read(root.At("square_size"), kSquareSize);
  b.square_size_tolerance =
      ToleranceOf(ReadTolerances(root, {{"square_size", kLengthTolerance}}), "square_size");
  b.margin = ReadOptional(root, "margin", kMargin);
  b.thickness = ReadOptional(root, "thickness", kTargetThickness);
  b.symmetric = root.At("symmetric").Bool();
  const int order = ChessboardSymmetryOrder(square_cols, square_rows);
  if (b.symmetric != (order > 1)) {
    root.At("symmetric").FailExpected(std::string(order > 1 ? "true" : "false") + " for " +
                                      std::to_string(square_cols) + "x" + std::to_string(square_rows) +
                                      " squares (pattern symmetry order " + std::to_string(order) + ")");
  }
  return b;
}

AprilGrid AprilGridFrom(const JsonNode& root, const fs::path& file) {
  RequireKind(root, "aprilgrid");
  CheckFixtureMembers(root, {"tag_cols", "tag_rows", "tag_size", "tag_spacing", "family", "first_tag_id",
                      "margin", "thickness"});
  CheckCommon(root, file);
  AprilGrid g;
  g.id = root.At("id").String();
  g.description = root.At("description").String();
  g.tag_cols = root.At("tag_cols").IntIn(1, kMaxTags, "a count of tags");
  g.tag_rows = root.At("tag_rows").IntIn(1, kMaxTags, "a count of tags");
  g.tag_size = Read(root.At("tag_size"), kTagSize);
  g.tag_spacing = Read(root.At("tag_spacing"), kTagSpacing);
  const JsonNode family = root.At("family");
  g.family = family.NonEmptyString();
  const auto known = std::find_if(kTagFamilies.begin(), kTagFamilies.end(),
                                  [&](const auto& f) { return f.first == g.family; });
  if (known == kTagFamilies.end()) {
    std::string names;
    for (const auto& [name, size] : kTagFamilies) names += (names.empty() ? "" : ", ") + std::string(name);
    family.FailExpected("an AprilTag family (" + names + ")");
  }
  // Every tag id of the grid must be a code of the family.
  const int max_first = known->second - g.num_tags();
  if (max_first < 0) {
    root.At("tag_cols").Fail("a grid of " + std::to_string(g.num_tags()) + " tags needs more codes than " +
                             g.family + " has (" + std::to_string(known->second) + ")");
  }
  g.first_tag_id = root.At("first_tag_id").IntIn(0, max_first, "a tag id such that all " +
                                                                   std::to_string(g.num_tags()) +
                                                                   " ids are " + g.family + " codes");
  g.margin = ReadOptional(root, "margin", kMargin);
  g.thickness = ReadOptional(root, "thickness", kTargetThickness);
  return g;
}

MirrorFixture MirrorFrom(const JsonNode& root, const fs::path& file) {
  const std::string kind = Kind(root);
  if (kind != "back-silvered" && kind != "first-surface") {
    root.At("kind").FailExpected("\"back-silvered\" or \"first-surface\"");
  }
  CheckFixtureMembers(root, {"glass_thickness", "refractive_index", "board_thickness", "board_id",
                      "tolerance_1sigma"});
  CheckCommon(root, file);
  MirrorFixture m;
  m.id = root.At("id").String();
  m.description = root.At("description").String();
  if (kind == "back-silvered") {
    m.kind = MirrorKind::kBackSilvered;
    m.glass_thickness = Read(root.At("glass_thickness"), kGlassThickness);
    m.refractive_index = Read(root.At("refractive_index"), kRefractiveIndex);
  } else {
    m.kind = MirrorKind::kFirstSurface;
    for (const char* key : {"glass_thickness", "refractive_index"}) {
      if (auto node = root.Find(key)) {
        node->Fail(std::string("unexpected member \"") + key +
                   "\" for a first-surface mirror (the glass is not on the light path)");
      }
    }
  }
  m.board_thickness = Read(root.At("board_thickness"), kBoardThickness);
  m.board_id = root.At("board_id").NonEmptyString();
  std::map<std::string, Range> tolerable = {{"board_thickness", kLengthTolerance}};
  if (m.kind == MirrorKind::kBackSilvered) {
    tolerable.insert({{"glass_thickness", kLengthTolerance}, {"refractive_index", kIndexTolerance}});
  }
  const auto tolerances = ReadTolerances(root, tolerable);
  m.board_thickness_tolerance = ToleranceOf(tolerances, "board_thickness");
  m.glass_thickness_tolerance = ToleranceOf(tolerances, "glass_thickness");
  m.refractive_index_tolerance = ToleranceOf(tolerances, "refractive_index");
  return m;
}

bool ValidId(std::string_view id) {
  if (id.empty()) return false;
  const auto ok = [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9'); };
  if (!ok(id.front())) return false;
  return std::all_of(id.begin(), id.end(), [&](char c) { return ok(c) || c == '-' || c == '.'; }) &&
         id.find("..") == std::string_view::npos;
}

}  // namespace

Chessboard LoadChessboard(const fs::path& file) {
  const Json json = ReadJsonFile(file.string());
  return ChessboardFrom(JsonNode(json, file.string()), file);
}

AprilGrid LoadAprilGrid(const fs::path& file) {
  const Json json = ReadJsonFile(file.string());
  return AprilGridFrom(JsonNode(json, file.string()), file);
}

MirrorFixture LoadMirror(const fs::path& file) { return ParseMirror(ReadJsonFile(file.string()), file); }

Target LoadTarget(const fs::path& file) { return ParseTarget(ReadJsonFile(file.string()), file); }

Target ParseTarget(const Json& json, const fs::path& file) {
  const JsonNode root(json, file.string());
  const std::string kind = Kind(root);
  if (kind == "chessboard") return ChessboardFrom(root, file);
  if (kind == "aprilgrid") return AprilGridFrom(root, file);
  root.At("kind").FailExpected("a target kind, \"chessboard\" or \"aprilgrid\"");
}

MirrorFixture ParseMirror(const Json& json, const fs::path& file) {
  return MirrorFrom(JsonNode(json, file.string()), file);
}

fs::path ResolveFixture(const fs::path& fixtures_root, std::string_view id) {
  if (!ValidId(id)) {
    throw std::invalid_argument("invalid fixture id \"" + std::string(id) +
                                "\": expected lower-case letters, digits, '-' and '.'");
  }
  const std::string name = std::string(id) + ".json";
  const std::array<fs::path, 2> candidates = {fixtures_root / "targets" / name,
                                              fixtures_root / "mirrors" / name};
  for (const fs::path& candidate : candidates) {
    if (fs::is_regular_file(candidate)) return candidate;
  }
  throw std::runtime_error("no fixture \"" + std::string(id) + "\": neither " +
                           candidates[0].string() + " nor " + candidates[1].string() + " exists");
}

Target LoadTargetById(const fs::path& fixtures_root, std::string_view id) {
  return LoadTarget(ResolveFixture(fixtures_root, id));
}

MirrorFixture LoadMirrorById(const fs::path& fixtures_root, std::string_view id) {
  return LoadMirror(ResolveFixture(fixtures_root, id));
}

const std::string& TargetId(const Target& target) {
  return std::visit([](const auto& t) -> const std::string& { return t.id; }, target);
}

std::vector<Eigen::Vector3d> ChessboardCorners(const Chessboard& board) {
  std::vector<Eigen::Vector3d> corners;
  corners.reserve(std::size_t(board.num_corners()));
  for (int row = 0; row < board.inner_rows; ++row) {
    for (int col = 0; col < board.inner_cols; ++col) {
      corners.emplace_back(col * board.square_size, row * board.square_size, 0.0);
    }
  }
  return corners;
}

std::vector<TargetPoint> AprilGridCorners(const AprilGrid& grid) {
  // Kalibr / AprilTag corner order within a tag.
  static constexpr std::array<std::array<int, 2>, 4> kCornerOffsets = {{{0, 0}, {1, 0}, {1, 1}, {0, 1}}};
  std::vector<TargetPoint> points;
  points.reserve(std::size_t(4 * grid.num_tags()));
  for (int t = 0; t < grid.num_tags(); ++t) {
    const int tag_id = grid.first_tag_id + t;
    const Eigen::Vector3d origin((t % grid.tag_cols) * grid.tag_pitch(),
                                 (t / grid.tag_cols) * grid.tag_pitch(), 0.0);
    for (int k = 0; k < 4; ++k) {
      const Eigen::Vector3d offset(kCornerOffsets[std::size_t(k)][0] * grid.tag_size,
                                   kCornerOffsets[std::size_t(k)][1] * grid.tag_size, 0.0);
      points.push_back({4 * tag_id + k, tag_id, origin + offset});
    }
  }
  return points;
}

std::vector<TargetPoint> TargetPoints(const Target& target) {
  if (const AprilGrid* grid = std::get_if<AprilGrid>(&target)) return AprilGridCorners(*grid);
  const std::vector<Eigen::Vector3d> corners = ChessboardCorners(std::get<Chessboard>(target));
  std::vector<TargetPoint> points;
  for (std::size_t i = 0; i < corners.size(); ++i) points.push_back({int(i), -1, corners[i]});
  return points;
}

int ChessboardSymmetryOrder(int square_cols, int square_rows) {
  // A rotation maps square (i, j) to another square; the pattern is
  // unchanged iff every square keeps its colour, i.e. the parity of i + j is
  // preserved: 180 deg maps (i, j) -> (C-1-i, R-1-j), 90 deg (C = R = n)
  // maps (i, j) -> (j, n-1-i).
  if (square_cols == square_rows && square_cols % 2 == 1) return 4;
  if ((square_cols + square_rows) % 2 == 0) return 2;
  return 1;
}

}  // namespace calbench
