// The ridge recording: what a marker shape-calibration bench measures and
// `cal-marker calibrate --recording FILE` reads (ShapeCalibration::Fit,
// shape_calibration.h). At each location (x, z, phi) the marker turns about
// its shaft (>= 2 full turns for a calibration location) and every frame
// stores the roll theta read from the rotation axis encoder, the shaft
// displacement t known relative to the location and the n ridge positions
// along the shaft.
//
// JSON (mm and rad; every double written in shortest round-trip form, so a
// written file reads back bit for bit):
//
//   {"format": "calbench-ridge-recording", "version": 1,
//    "units": {"length": "mm", "angle": "rad"},
//    "marker": {"shape_id": "stoll2012-example2",        // nominal shape, fixtures/markers/<id>.json
//               "fixture": "fixtures/markers/....json",  // as the bench named it ("" if none)
//               "ridges": 3},                            // n
//    "ridge_noise_mm": 0.1,      // delta l the bench states (0: not stated)
//    "calibration": [{"x": 0, "z": 50, "phi": 0.5236,   // mm, mm, rad
//                     "frames": [[theta, t, l_1, ..., l_n], ...]}, ...],
//    "validation": [...],        // held-out locations, same form (may be empty)
//    "provenance": {...}}        // as a calibration document's (calibration_document.h)
//
// A ridge not detected in a frame is null (NaN in memory).
//
// CSV (another lab's export), one frame a row:
//
//   # shape: stoll2012-example2       <- optional '#' header lines
//   # ridge_noise_mm: 0.1
//   location,x_mm,z_mm,phi_deg,theta_rad,t_mm,l1,l2,l3
//   0,0,50,30,0.0065,0,1.02,3.98,7.01
//
// Columns in that order (names checked, any case); l1..ln give n; a location
// is its label in the first column, its rows need not be contiguous but its
// x, z, phi must agree; an empty field, "nan" or "null" for a ridge is not
// detected. Every location of a CSV is a calibration location. Blank lines
// and lines starting with '#' are skipped.
//
// Errors name the file and where (JSON Pointer, or CSV line) and what to
// fix: DocumentError for JSON, RidgeRecordingError for CSV and for
// consistency problems found after parsing.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "libcal/io/atomic_file.h"
#include "libcal/io/calibration_document.h"
#include "libcal/marker/shape_calibration.h"

namespace calbench {

inline constexpr int kRidgeRecordingVersion = 1;

// A recording that cannot be used; what() is the whole message, starting
// with the file ("rec.csv: line 12: ...").
class RidgeRecordingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct RidgeRecording {
  std::string shape_id;       // the nominal shape's fixture id ("" if the file does not say)
  std::string shape_fixture;  // its file as the bench named it ("" if none)
  int ridges = 0;             // n, 2 .. kMaxMarkerRidges
  double ridge_noise_mm = 0;  // delta l the bench states; 0 = not stated
  std::vector<LocationRecording> calibration;  // the locations the shape is fitted at
  std::vector<LocationRecording> validation;   // held-out locations (may be empty)
  Provenance provenance;
};

// The JSON form (throws std::invalid_argument for a frame whose size is not
// n or a non-finite theta, t or location: such a file is never written).
nlohmann::json RidgeRecordingToJson(const RidgeRecording& recording);
// Parses and checks; source names the file in errors.
RidgeRecording RidgeRecordingFromJson(const nlohmann::json& json, const std::string& source);
// The CSV import (see above).
RidgeRecording ParseRidgeRecordingCsv(std::string_view text, const std::string& source);

// Reads a file: JSON when its first non-blank character is '{', else CSV.
RidgeRecording ReadRidgeRecording(const std::filesystem::path& path);
// Writes the JSON form atomically (an existing file is refused unless
// options.force, which keeps it as a .bak; WriteFileAtomically).
WriteResult WriteRidgeRecording(const std::filesystem::path& path, const RidgeRecording& recording,
                                const WriteOptions& options = {});

}  // namespace calbench
