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

// OpenCV's distortion vector for a model, or nullopt if the model has no
// OpenCV equivalent (same rule as RosCameraInfoYaml; OPENCV4 stays 4 long).
std::optional<std::vector<double>> OpenCvDistortion(const LensModel& model);

}  // namespace calbench
