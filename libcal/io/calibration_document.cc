#include "libcal/io/calibration_document.h"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <array>
#include <map>
#include <sstream>
#include <stdexcept>

#include "libcal/io/document_error.h"
#include "libcal/io/json_format.h"
#include "libcal/io/lens_model.h"
#include "libcal/io/schema_validation.h"

namespace calbench {
namespace {

using Json = nlohmann::json;

constexpr std::array<std::pair<DocumentKind, std::string_view>, 6> kKindNames = {{
    {DocumentKind::kCameraIntrinsics, "camera-intrinsics"},
    {DocumentKind::kCameraToTransducer, "camera-to-transducer"},
    {DocumentKind::kImageToTransducer, "image-to-transducer"},
    {DocumentKind::kMarkerShape, "marker-shape"},
    {DocumentKind::kChainEvaluation, "chain-evaluation"},
    {DocumentKind::kAxisTest, "axis-test"},
}};

// Member order in written files: what a reader looks for first comes first.
constexpr std::array<std::string_view, 43> kKeyOrder = {
    "schema_version", "kind", "units", "length", "angle", "frames", "transforms", "cameras",
    "residuals", "results", "provenance", "name", "description", "to", "from", "frame",
    "twist_order", "perturbation", "matrix", "covariance", "lensmodel", "intrinsics",
    "imager_size", "rms_px", "intrinsics_covariance", "count", "rms", "mean", "max",
    "percentiles", "p", "value", "tool", "tool_version", "git_hash", "utc_time", "operator",
    "host", "inputs", "path", "sha256", "fixture_ids", "command_line"};

constexpr std::array<std::string_view, 7> kResidualFixedMembers = {
    "name", "units", "count", "rms", "mean", "max", "percentiles"};

// Relative tolerances for covariances: a solver's (J^T J)^-1 is symmetric
// to rounding, so anything beyond 1e-9 of the largest entry is a real error.
constexpr double kSymmetryTolerance = 1e-9;
constexpr double kPsdTolerance = 1e-9;

std::string Format(double x) {
  std::ostringstream s;
  s.precision(6);
  s << x;
  return s.str();
}

// ---- Writing ---------------------------------------------------------------

Json MatrixToJson(const Eigen::MatrixXd& m) {
  Json rows = Json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    Json row = Json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(std::move(row));
  }
  return rows;
}

Json FrameToJson(const FrameRecord& f) {
  Json j{{"name", f.name}, {"description", f.description}};
  if (f.axes) j["axes"] = {{"origin", f.axes->origin}, {"x", f.axes->x}, {"y", f.axes->y}, {"z", f.axes->z}};
  return j;
}

Json TransformToJson(const NamedTransform& t) {
  Json j = {{"name", t.name}, {"to", t.to}, {"from", t.from},
            {"matrix", MatrixToJson(t.transform.matrix())}};
  if (t.covariance) {
    j["covariance"] = {
        {"twist_order", "omega_v"},
        {"perturbation", t.covariance->side == PerturbationSide::kLeft ? "left" : "right"},
        {"matrix", MatrixToJson(t.covariance->matrix)}};
  }
  return j;
}

Json CameraToJson(const CameraRecord& c) {
  Json j = {{"name", c.name},
            {"frame", c.frame},
            {"lensmodel", c.lensmodel},
            {"intrinsics", c.intrinsics},
            {"imager_size", {c.imager_size[0], c.imager_size[1]}},
            {"rms_px", c.rms_px}};
  if (c.intrinsics_covariance) j["intrinsics_covariance"] = MatrixToJson(*c.intrinsics_covariance);
  return j;
}

Json ResidualToJson(const ResidualSummary& r) {
  if (!r.extra.is_object()) {
    throw std::invalid_argument("ResidualSummary '" + r.name + "': extra must be a JSON object");
  }
  Json j = r.extra;
  for (std::string_view key : kResidualFixedMembers) {
    if (j.contains(key)) {
      throw std::invalid_argument("ResidualSummary '" + r.name + "': extra member '" +
                                  std::string(key) + "' collides with a fixed member");
    }
  }
  Json percentiles = Json::array();
  for (const Percentile& p : r.percentiles) percentiles.push_back({{"p", p.p}, {"value", p.value}});
  j.update({{"name", r.name}, {"units", r.units}, {"count", r.count}, {"rms", r.rms},
            {"mean", r.mean}, {"max", r.max}, {"percentiles", std::move(percentiles)}});
  return j;
}


// The free-form parts of a document are copied (recursively) into its JSON:
// hold them to the reader's limits first, so that no in-memory value the
// reader would refuse can overflow the stack on the way.
void CheckFreeFormLimits(const CalibrationDocument& doc, const std::string& source) {
  CheckJsonLimits(doc.results, source, "/results");
  for (std::size_t i = 0; i < doc.residuals.size(); ++i) {
    CheckJsonLimits(doc.residuals[i].extra, source, "/residuals/" + std::to_string(i));
  }
}

template <typename T, typename F>
Json ArrayToJson(const std::vector<T>& items, F&& convert) {
  Json out = Json::array();
  for (const T& item : items) out.push_back(convert(item));
  return out;
}

// ---- Reading ---------------------------------------------------------------

Eigen::MatrixXd ReadMatrix(const JsonNode& node, std::size_t rows, std::size_t cols) {
  node.ArraySize(rows);
  Eigen::MatrixXd m(rows, cols);
  for (std::size_t r = 0; r < rows; ++r) {
    const JsonNode row = node.At(r);
    row.ArraySize(cols);
    for (std::size_t c = 0; c < cols; ++c) m(Eigen::Index(r), Eigen::Index(c)) = row.At(c).Number();
  }
  return m;
}

std::vector<std::string> ReadStrings(const JsonNode& node) {
  std::vector<std::string> out;
  for (std::size_t i = 0, n = node.ArraySize(); i < n; ++i) out.push_back(node.At(i).String());
  return out;
}

// Symmetric within tolerance, then PSD via the eigenvalues of the
// symmetrised matrix (exact symmetry is not expected from a solver).
void CheckCovariance(const JsonNode& node, const Eigen::MatrixXd& c) {
  const double scale = std::max(c.cwiseAbs().maxCoeff(), 1e-300);
  for (Eigen::Index r = 0; r < c.rows(); ++r) {
    for (Eigen::Index k = r + 1; k < c.cols(); ++k) {
      if (std::abs(c(r, k) - c(k, r)) > kSymmetryTolerance * scale) {
        node.At(std::size_t(r)).At(std::size_t(k)).Fail(
            "expected a symmetric covariance: [" + std::to_string(r) + "][" + std::to_string(k) +
            "] = " + Format(c(r, k)) + " but [" + std::to_string(k) + "][" + std::to_string(r) +
            "] = " + Format(c(k, r)));
      }
    }
  }
  const Eigen::MatrixXd sym = 0.5 * (c + c.transpose());
  const Eigen::VectorXd eig = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(sym).eigenvalues();
  // Entries near the double range overflow in the solver; NaN eigenvalues
  // would pass the test below.
  if (!eig.allFinite()) node.Fail("expected a covariance, got entries too large to be one (" + Format(scale) + ")");
  if (eig.minCoeff() < -kPsdTolerance * std::max(eig.cwiseAbs().maxCoeff(), 1e-300)) {
    node.Fail("expected a positive semi-definite covariance, smallest eigenvalue is " +
              Format(eig.minCoeff()));
  }
}

RigidTransform ReadRigidMatrix(const JsonNode& node) {
  const Eigen::Matrix4d m = ReadMatrix(node, 4, 4);
  for (int c = 0; c < 4; ++c) {
    if (m(3, c) != (c == 3 ? 1.0 : 0.0)) {
      node.At(3).At(std::size_t(c)).FailExpected(
          std::string("exactly ") + (c == 3 ? "1" : "0") + " (the last row is 0 0 0 1)");
    }
  }
  const Eigen::Matrix3d R = m.topLeftCorner<3, 3>();
  const double orthogonality = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (orthogonality > kRotationTolerance || std::abs(det - 1) > kRotationTolerance) {
    node.Fail("expected a rotation block with R^T R = I and det R = +1 (tolerance " +
              Format(kRotationTolerance) + "), got max |R^T R - I| = " + Format(orthogonality) +
              ", det R = " + Format(det));
  }
  return RigidTransform(R, m.topRightCorner<3, 1>());
}

class FrameSet {
 public:
  void Add(const JsonNode& name_node) {
    const std::string name = name_node.String();
    if (auto it = seen_.find(name); it != seen_.end()) {
      name_node.Fail("duplicate frame name \"" + name + "\" (first at " + it->second + ")");
    }
    seen_.emplace(name, name_node.pointer());
  }
  std::string Require(const JsonNode& ref) const {
    const std::string name = ref.String();
    if (!seen_.contains(name)) ref.Fail("frame \"" + name + "\" is not listed in /frames");
    return name;
  }

 private:
  std::map<std::string, std::string> seen_;  // name -> pointer of first use
};

// Unique names among siblings (transforms, cameras, residuals).
class NameSet {
 public:
  std::string Add(const JsonNode& name_node) {
    std::string name = name_node.String();
    if (auto it = seen_.find(name); it != seen_.end()) {
      name_node.Fail("duplicate name \"" + name + "\" (first at " + it->second + ")");
    }
    seen_.emplace(name, name_node.pointer());
    return name;
  }

 private:
  std::map<std::string, std::string> seen_;
};

void CheckTransformName(const JsonNode& node, const std::string& name, const std::string& to,
                        const std::string& from) {
  const std::string expected = "T_" + to + "_" + from;
  if (name == expected || (name.starts_with(expected + "@") && name.size() > expected.size() + 1)) {
    return;
  }
  node.FailExpected("\"" + expected + "\" or \"" + expected +
                    "@<qualifier>\" (T_<to>_<from> maps frame-" + from + " points into frame " + to + ")");
}

TransformCovariance ReadTransformCovariance(const JsonNode& node) {
  TransformCovariance cov;
  const JsonNode matrix = node.At("matrix");
  cov.matrix = ReadMatrix(matrix, 6, 6);
  CheckCovariance(matrix, cov.matrix);
  const std::string side = node.At("perturbation").String();
  if (side != "left" && side != "right") node.At("perturbation").FailExpected("\"left\" or \"right\"");
  cov.side = side == "left" ? PerturbationSide::kLeft : PerturbationSide::kRight;
  if (node.At("twist_order").String() != "omega_v") node.At("twist_order").FailExpected("\"omega_v\"");
  return cov;
}

NamedTransform ReadTransform(const JsonNode& node, const FrameSet& frames, NameSet* names) {
  NamedTransform t;
  t.name = names->Add(node.At("name"));
  t.to = frames.Require(node.At("to"));
  t.from = frames.Require(node.At("from"));
  CheckTransformName(node.At("name"), t.name, t.to, t.from);
  t.transform = ReadRigidMatrix(node.At("matrix"));
  if (auto cov = node.Find("covariance")) t.covariance = ReadTransformCovariance(*cov);
  return t;
}

std::vector<double> ReadIntrinsics(const JsonNode& node, const std::string& lensmodel,
                                   const JsonNode& lensmodel_node) {
  const std::optional<int> count = LensModelIntrinsicsCount(lensmodel);
  if (!count) {
    lensmodel_node.Fail("unknown lens model \"" + lensmodel +
                        "\"; expected one of: " + SupportedLensModelsDescription());
  }
  const std::size_t n = node.ArraySize();
  if (n != std::size_t(*count)) {
    node.Fail("expected " + std::to_string(*count) + " intrinsics for " + lensmodel + ", got " +
              std::to_string(n));
  }
  std::vector<double> values;
  for (std::size_t i = 0; i < n; ++i) values.push_back(node.At(i).Number());
  for (std::size_t i = 0; i < 2; ++i) {
    if (!(values[i] > 0)) node.At(i).FailExpected("a focal length > 0 px");
  }
  return values;
}

CameraRecord ReadCamera(const JsonNode& node, const FrameSet& frames, NameSet* names) {
  CameraRecord c;
  c.name = names->Add(node.At("name"));
  c.frame = frames.Require(node.At("frame"));
  c.lensmodel = node.At("lensmodel").String();
  c.intrinsics = ReadIntrinsics(node.At("intrinsics"), c.lensmodel, node.At("lensmodel"));
  const JsonNode size = node.At("imager_size");
  size.ArraySize(2);
  c.imager_size = {size.At(0).PositiveInt(), size.At(1).PositiveInt()};
  if (auto cov = node.Find("intrinsics_covariance")) {
    c.intrinsics_covariance = ReadMatrix(*cov, c.intrinsics.size(), c.intrinsics.size());
    CheckCovariance(*cov, *c.intrinsics_covariance);
  }
  c.rms_px = node.At("rms_px").NonNegativeNumber();
  return c;
}

ResidualSummary ReadResidual(const JsonNode& node, NameSet* names) {
  ResidualSummary r;
  r.name = names->Add(node.At("name"));
  r.units = node.At("units").String();
  r.count = node.At("count").Integer();
  r.rms = node.At("rms").NonNegativeNumber();
  r.mean = node.At("mean").Number();
  r.max = node.At("max").Number();
  const JsonNode percentiles = node.At("percentiles");
  for (std::size_t i = 0, n = percentiles.ArraySize(); i < n; ++i) {
    const JsonNode p = percentiles.At(i);
    r.percentiles.push_back({p.At("p").Number(), p.At("value").Number()});
  }
  r.extra = node.value();
  for (std::string_view key : kResidualFixedMembers) r.extra.erase(std::string(key));
  return r;
}


// Before the schema so that a file from a newer calbench is reported as
// such, not as a list of unknown members.
void CheckSchemaVersion(const Json& json, const std::string& source) {
  if (!json.is_object()) return;  // the schema reports it
  const auto it = json.find("schema_version");
  if (it == json.end() || !it->is_number_integer()) return;
  if (it->get<long long>() > kCalibrationDocumentSchemaVersion) {
    throw DocumentError(source, "/schema_version",
                        "schema_version " + it->dump() + " is newer than this reader supports (" +
                            std::to_string(kCalibrationDocumentSchemaVersion) +
                            "); update calbench to read this file");
  }
}

template <typename T, typename F>
std::vector<T> ReadArray(const JsonNode& node, F&& read) {
  std::vector<T> out;
  for (std::size_t i = 0, n = node.ArraySize(); i < n; ++i) out.push_back(read(node.At(i)));
  return out;
}

}  // namespace

Json ProvenanceToJson(const Provenance& p) {
  Json inputs = Json::array();
  for (const InputFile& in : p.inputs) inputs.push_back({{"path", in.path}, {"sha256", in.sha256}});
  return {{"tool", p.tool},         {"tool_version", p.tool_version},
          {"git_hash", p.git_hash}, {"utc_time", p.utc_time},
          {"operator", p.operator_name}, {"host", p.host},
          {"inputs", std::move(inputs)}, {"fixture_ids", p.fixture_ids},
          {"command_line", p.command_line}};
}

Provenance ReadProvenance(const JsonNode& node) {
  Provenance p;
  p.tool = node.At("tool").String();
  p.tool_version = node.At("tool_version").String();
  p.git_hash = node.At("git_hash").String();
  p.utc_time = node.At("utc_time").String();
  p.operator_name = node.At("operator").String();
  p.host = node.At("host").String();
  const JsonNode inputs = node.At("inputs");
  for (std::size_t i = 0, n = inputs.ArraySize(); i < n; ++i) {
    p.inputs.push_back({inputs.At(i).At("path").String(), inputs.At(i).At("sha256").String()});
  }
  p.fixture_ids = ReadStrings(node.At("fixture_ids"));
  p.command_line = ReadStrings(node.At("command_line"));
  return p;
}

std::string_view ToString(DocumentKind kind) {
  for (const auto& [k, name] : kKindNames) {
    if (k == kind) return name;
  }
  throw std::invalid_argument("invalid DocumentKind");
}

std::optional<DocumentKind> ParseDocumentKind(std::string_view text) {
  for (const auto& [k, name] : kKindNames) {
    if (name == text) return k;
  }
  return std::nullopt;
}

const FrameRecord* CalibrationDocument::FindFrame(std::string_view name) const {
  for (const FrameRecord& f : frames) {
    if (f.name == name) return &f;
  }
  return nullptr;
}

const NamedTransform* CalibrationDocument::FindTransform(std::string_view name) const {
  for (const NamedTransform& t : transforms) {
    if (t.name == name) return &t;
  }
  return nullptr;
}

const CameraRecord* CalibrationDocument::FindCamera(std::string_view name) const {
  for (const CameraRecord& c : cameras) {
    if (c.name == name) return &c;
  }
  return nullptr;
}

FrameAxes CameraFrameAxes() {
  return {"optical centre", "right in the image (increasing pixel column)",
          "down in the image (increasing pixel row)", "forward along the optical axis"};
}

FrameAxes ChessboardFrameAxes() {
  return {"first inner corner", "along its row of inner corners (increasing column index)",
          "along its column of inner corners (increasing row index)",
          "x cross y: into the board, away from the printed face"};
}

FrameAxes ReadFrameAxes(const JsonNode& node) {
  node.RequireObject();
  for (const auto& [key, value] : node.value().items()) {
    if (key != "origin" && key != "x" && key != "y" && key != "z") {
      node.At(key).Fail("unknown member \"" + key + "\" (axes have origin, x, y and z)");
    }
  }
  return {node.At("origin").NonEmptyString(), node.At("x").NonEmptyString(),
          node.At("y").NonEmptyString(), node.At("z").NonEmptyString()};
}

Json ToJson(const CalibrationDocument& doc) {
  CheckFreeFormLimits(doc, "<memory>");
  return {{"schema_version", doc.schema_version},
          {"kind", ToString(doc.kind)},
          {"units", {{"length", "mm"}, {"angle", "rad"}}},
          {"frames", ArrayToJson(doc.frames, FrameToJson)},
          {"transforms", ArrayToJson(doc.transforms, TransformToJson)},
          {"cameras", ArrayToJson(doc.cameras, CameraToJson)},
          {"residuals", ArrayToJson(doc.residuals, ResidualToJson)},
          {"results", doc.results},
          {"provenance", ProvenanceToJson(doc.provenance)}};
}

CalibrationDocument FromJson(const Json& json, const std::string& source) {
  CheckSchemaVersion(json, source);
  ValidateCalibrationDocumentSchema(json, source);
  const JsonNode root(json, source);
  CalibrationDocument doc;
  doc.schema_version = int(root.At("schema_version").Integer());
  doc.kind = *ParseDocumentKind(root.At("kind").String());  // enum checked by the schema
  FrameSet frame_set;
  doc.frames = ReadArray<FrameRecord>(root.At("frames"), [&](const JsonNode& f) {
    frame_set.Add(f.At("name"));
    const std::optional<JsonNode> axes = f.Find("axes");
    return FrameRecord{f.At("name").String(), f.At("description").String(),
                       axes ? std::optional(ReadFrameAxes(*axes)) : std::nullopt};
  });
  NameSet transform_names, camera_names, residual_names;
  doc.transforms = ReadArray<NamedTransform>(root.At("transforms"), [&](const JsonNode& t) {
    return ReadTransform(t, frame_set, &transform_names);
  });
  doc.cameras = ReadArray<CameraRecord>(root.At("cameras"), [&](const JsonNode& c) {
    return ReadCamera(c, frame_set, &camera_names);
  });
  doc.residuals = ReadArray<ResidualSummary>(root.At("residuals"), [&](const JsonNode& r) {
    return ReadResidual(r, &residual_names);
  });
  doc.results = root.At("results").value();
  doc.provenance = ReadProvenance(root.At("provenance"));
  return doc;
}

CalibrationDocument ParseDocument(std::string_view text, const std::string& source) {
  return FromJson(ParseJsonText(text, source), source);
}

CalibrationDocument ReadDocument(const std::filesystem::path& path) {
  return FromJson(ReadJsonFile(path.string()), path.string());
}

std::string SerializeDocument(const CalibrationDocument& doc) { return FormatJson(ToJson(doc), kKeyOrder); }

WriteResult WriteDocument(const std::filesystem::path& path, const CalibrationDocument& doc,
                          const WriteOptions& options) {
  CheckFreeFormLimits(doc, path.string());
  const Json json = ToJson(doc);
  FromJson(json, path.string());  // never write a file the reader would reject
  return WriteFileAtomically(path, FormatJson(json, kKeyOrder), options);
}

}  // namespace calbench
