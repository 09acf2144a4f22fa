// Text exports of a solved camera for other tools.
#pragma once

#include <optional>
#include <string>

#include "libcal/camera/lens_model.h"

namespace calbench {

// ROS camera_info YAML (camera_calibration_parsers' format). Only
// LENSMODEL_PINHOLE (plumb_bob, zeros), OPENCV4/5 (plumb_bob, 5
// coefficients, k3 = 0 for OPENCV4) and OPENCV8 (rational_polynomial) have
// a ROS equivalent; nullopt for other models.
std::optional<std::string> RosCameraInfoYaml(const LensModel& model, const std::string& camera_name);

// Whether a lens model (by mrcal name) has an OpenCV / ROS equivalent:
// LENSMODEL_PINHOLE, OPENCV4, OPENCV5 and OPENCV8. The one rule behind
// OpenCvDistortion and RosCameraInfoYaml, usable before solving.
bool HasOpenCvEquivalent(const std::string& lensmodel);
// The models that have one, for messages.
inline constexpr const char* kOpenCvEquivalentModels =
    "LENSMODEL_PINHOLE, LENSMODEL_OPENCV4, LENSMODEL_OPENCV5, LENSMODEL_OPENCV8";

// The text of an mrcal .cameramodel file for model (mrcal's own writer,
// through an in-memory file: nothing touches the disk). Throws
// std::runtime_error if mrcal cannot write it.
std::string MrcalCameramodelText(const LensModel& model);

// OpenCV's distortion vector for a model, or nullopt if the model has no
// OpenCV equivalent (same rule as RosCameraInfoYaml; OPENCV4 stays 4 long).
std::optional<std::vector<double>> OpenCvDistortion(const LensModel& model);

}  // namespace calbench
