// The calibration document: one versioned JSON format that every calbench
// tool writes and every tracker reads.
//
// The JSON layout is specified by calibration-document.schema.json (shipped
// in share/calbench and compiled into this library). In short:
//
//   {
//     "schema_version": 1,
//     "kind": "camera-to-transducer",
//     "units": {"length": "mm", "angle": "rad"},
//     "frames": [{"name": "camera", "description": "...",
//                 "axes": {"origin": ..., "x": ..., "y": ..., "z": ...}}, ...],  // axes optional
//     "transforms": [{
//        "name": "T_camera_transducerboard", "to": "camera", "from": "transducerboard",
//        "matrix": [[r00, r01, r02, tx], [...], [...], [0, 0, 0, 1]],   // row-major 4x4
//        "covariance": {"twist_order": "omega_v", "perturbation": "left",
//                       "matrix": [[6 x 6]]}}],                         // optional
//     "cameras": [{"name": "cam0", "frame": "camera", "lensmodel": "LENSMODEL_OPENCV5",
//                  "intrinsics": [fx, fy, cx, cy, ...], "imager_size": [w, h],
//                  "intrinsics_covariance": [[N x N]], "rms_px": 0.21}], // covariance optional
//     "residuals": [{"name": "reprojection", "units": "px", "count": 7000, "rms": ...,
//                    "mean": ..., "max": ..., "percentiles": [{"p": 50, "value": ...}],
//                    "<any kind-specific member>": ...}],
//     "results": {...free form...},
//     "provenance": {"tool": ..., "tool_version": ..., "git_hash": ..., "utc_time":
//                    "2026-12-13T02:47:10Z", "operator": ..., "host": ..., "inputs":
//                    [{"path": ..., "sha256": ...}], "fixture_ids": [...],
//                    "command_line": [...]}
//   }
//
// Conventions: T_a_b maps frame-b points into frame a (p_a = T_a_b * p_b);
// a transform's name must be "T_<to>_<from>", optionally followed by
// "@<qualifier>" (e.g. "T_tracker_needle@truth") when several transforms
// relate the same two frames. Millimetres and radians everywhere.
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/geometry/transform_covariance.h"  // TransformCovariance
#include "libcal/io/atomic_file.h"

namespace calbench {

class JsonNode;  // libcal/io/document_error.h

// The schema_version this library writes and the only one it reads.
inline constexpr int kCalibrationDocumentSchemaVersion = 1;

enum class DocumentKind {
  kCameraIntrinsics,    // "camera-intrinsics"
  kCameraToTransducer,  // "camera-to-transducer"
  kImageToTransducer,   // "image-to-transducer"
  kMarkerShape,         // "marker-shape"
  kChainEvaluation,     // "chain-evaluation"
  kAxisTest,            // "axis-test"
};

// The JSON spelling of a kind, and its inverse (nullopt if unknown).
std::string_view ToString(DocumentKind kind);
std::optional<DocumentKind> ParseDocumentKind(std::string_view text);

// Where a frame's origin is and where its axes point, in words a person
// can check against the hardware. JSON: {"origin", "x", "y", "z"}, each a
// non-empty string.
struct FrameAxes {
  std::string origin;
  std::string x, y, z;
  bool operator==(const FrameAxes&) const = default;
};

// The conventions of calbench's frames, for the tools that write them.
// A camera's optical frame (mrcal's and OpenCV's): origin at the optical
// centre, x right in the image, y down, z forward along the optical axis.
FrameAxes CameraFrameAxes();
// A chessboard's frame (OpenCV's object points (col * s, row * s, 0)):
// origin at the first inner corner, x along its row of inner corners
// (column index increasing), y along its column (row index increasing),
// z = x cross y, into the board (away from the printed face).
FrameAxes ChessboardFrameAxes();

struct FrameRecord {
  std::string name;         // identifier: [A-Za-z][A-Za-z0-9_]*
  std::string description;  // what it is attached to, how its axes point
  // The axes spelled out; every calbench tool writes them, documents
  // written before they existed have none.
  std::optional<FrameAxes> axes;
};

struct NamedTransform {
  std::string name;  // "T_<to>_<from>" or "T_<to>_<from>@<qualifier>"
  std::string to;    // a in T_a_b; must be listed in CalibrationDocument::frames
  std::string from;  // b in T_a_b; must be listed too
  RigidTransform transform;  // stored as a row-major 4x4 "matrix"
  std::optional<TransformCovariance> covariance;
};

struct CameraRecord {
  std::string name;
  std::string frame;      // the camera's optical frame; must be listed in frames
  std::string lensmodel;  // mrcal name, e.g. "LENSMODEL_OPENCV5"
  // mrcal's intrinsics vector: fx, fy, cx, cy (px), then distortion; its
  // length must match the lens model (see LensModelIntrinsicsCount).
  std::vector<double> intrinsics;
  std::array<int, 2> imager_size = {0, 0};  // width, height, px
  // N x N (N = intrinsics.size()), symmetric positive semi-definite.
  std::optional<Eigen::MatrixXd> intrinsics_covariance;
  double rms_px = 0;  // RMS reprojection error of the intrinsics fit
};

struct Percentile {
  double p = 0;      // 0..100
  double value = 0;  // in the summary's units
};

// Statistics of one set of residuals (reprojection, point-to-line, ...).
struct ResidualSummary {
  std::string name;   // identifier, e.g. "reprojection"
  std::string units;  // "px", "mm" or "rad"
  long long count = 0;
  double rms = 0;
  double mean = 0;
  double max = 0;
  std::vector<Percentile> percentiles;
  // Kind-specific members, written next to the fixed ones. Must be an
  // object whose keys do not collide with the fixed member names.
  nlohmann::json extra = nlohmann::json::object();
};

struct InputFile {
  std::string path;    // as given on the command line
  std::string sha256;  // lower-case hex of the content (see Sha256File)
};

// Where a document came from; see MakeProvenance (provenance.h).
struct Provenance {
  std::string tool;          // program name, e.g. "calbench-intrinsics"
  std::string tool_version;  // e.g. "0.1.0"
  std::string git_hash;      // source revision, or "unknown"
  std::string utc_time;      // ISO-8601 UTC, "2026-12-13T02:47:10Z"
  std::string operator_name;  // JSON "operator"
  std::string host;
  std::vector<InputFile> inputs;
  std::vector<std::string> fixture_ids;   // fixtures/targets, fixtures/mirrors ids
  std::vector<std::string> command_line;  // argv
};

struct CalibrationDocument {
  int schema_version = kCalibrationDocumentSchemaVersion;
  DocumentKind kind = DocumentKind::kCameraIntrinsics;
  // units are not a field: they are always mm and rad, written as such and
  // anything else is rejected on reading.
  std::vector<FrameRecord> frames;
  std::vector<NamedTransform> transforms;
  std::vector<CameraRecord> cameras;
  std::vector<ResidualSummary> residuals;
  nlohmann::json results = nlohmann::json::object();  // kind-specific, free form
  Provenance provenance;

  // Look-ups by name; nullptr if absent.
  const FrameRecord* FindFrame(std::string_view name) const;
  const NamedTransform* FindTransform(std::string_view name) const;
  const CameraRecord* FindCamera(std::string_view name) const;
};

// Tolerance on |R^T R - I| (max abs entry) and |det R - 1|.
inline constexpr double kRotationTolerance = 1e-6;

// Reads {"origin", "x", "y", "z"} (each a non-empty string, nothing else),
// e.g. a fixture's description of its frame; DocumentError otherwise.
FrameAxes ReadFrameAxes(const JsonNode& node);

// A document's "provenance" member and back (also used by other files that
// record where their data came from, e.g. a marker ridge recording).
nlohmann::json ProvenanceToJson(const Provenance& provenance);
Provenance ReadProvenance(const JsonNode& node);

// The JSON form of doc. Does not validate; WriteDocument does. Throws
// std::invalid_argument if ResidualSummary::extra is not an object or uses a
// reserved member name (the JSON would otherwise be ambiguous), and
// DocumentError if results or an extra breaks the reader's limits
// (CheckJsonLimits: nesting, string length), before copying them.
nlohmann::json ToJson(const CalibrationDocument& doc);

// Converts and fully validates JSON: the schema_version is checked first (a
// newer file gets a clear "newer than supported" error), then the reader's
// limits (CheckJsonLimits: nesting depth, string length; at most 256 bytes
// for a name the schema matches against a pattern) before anything
// recursive runs, then the published schema, then the checks a schema
// cannot express: rotations orthonormal with det +1 (kRotationTolerance),
// last matrix row 0 0 0 1, covariances symmetric PSD, referenced frames
// listed, names unique, transform names matching their frames, intrinsics
// count matching the lens model. Throws
// DocumentError naming source, the JSON Pointer and the expectation.
CalibrationDocument FromJson(const nlohmann::json& json, const std::string& source = "<memory>");

// Parses text (FromJson after JSON parsing); malformed or truncated JSON is
// a DocumentError naming source.
CalibrationDocument ParseDocument(std::string_view text, const std::string& source = "<memory>");

// Reads and validates a document file. Every failure is a DocumentError
// whose message starts with the path.
CalibrationDocument ReadDocument(const std::filesystem::path& path);

// The exact bytes WriteDocument stores: pretty-printed JSON (2-space indent,
// trailing newline). Doubles are printed with round-trip precision, so
// ReadDocument(WriteDocument(doc)) reproduces every number bit for bit.
std::string SerializeDocument(const CalibrationDocument& doc);

// Validates doc (the same checks as ReadDocument; an invalid document is
// never written, the error names path), then writes it with
// WriteFileAtomically: an existing file is refused unless options.force,
// which keeps the old file as "<path>.bak-<UTC>".
WriteResult WriteDocument(const std::filesystem::path& path, const CalibrationDocument& doc,
                          const WriteOptions& options = {});

}  // namespace calbench
