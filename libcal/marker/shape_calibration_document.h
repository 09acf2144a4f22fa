// The marker-shape calibration document: a ShapeCalibration stored as a
// calibration document of kind "marker-shape" (libcal/io/calibration_document.h)
// that a tracker loads. Its "results":
//
//   {"nominal_shape": {a marker shape in the fixture form, "pieces"},
//    "mm_per_radian": w of eq. (38),
//    "locations": [{"x", "z" (mm), "phi" (rad),
//                   "ridges": [{"poly": [a0], "cos": [...], "sin": [...]}, ... n],  // method 1, mm
//                   "theta_error": {...} (rad), "t_error": {...} (mm),            // method 2
//                   "order", "cv_rms", "theta_order", "theta_cv_rms", "t_order", "t_cv_rms",
//                   "frames", "rejected_frames", "ridge_noise_mm"}]}   // the robust fit's residual
//                   statistics (frames with a ridge seen, rejected as outliers, the cut's noise;
//                   optional when read: 0)
#pragma once

#include <string>

#include "libcal/io/calibration_document.h"
#include "libcal/marker/shape_calibration.h"

namespace calbench {

CalibrationDocument ShapeCalibrationToDocument(const ShapeCalibration& calibration, Provenance provenance);

// Throws DocumentError naming source and the JSON Pointer for a document of
// another kind or malformed results, and ShapeCalibrationError for
// duplicate or too few locations (as ShapeCalibration's constructor).
ShapeCalibration ShapeCalibrationFromDocument(const CalibrationDocument& document, const std::string& source);

}  // namespace calbench
