// The tracker's calibration, loaded through calbench::tracker (the installed
// package libcalbench_tracker.so: documents, camera-model files, lens model)
// and nothing else, as an outside tracker would. This file includes only
// that package's headers.
//
//   camera intrinsics     any camera-model file ReadCameraModel reads
//   camera-to-transducer  T_camera_transducer (cal-mirror)
//   image-to-transducer   T_transducer_image and its pixel spacing (cal-wedge), optional
//
// Refused, with the reason: a missing or unreadable file, a document of the
// wrong kind or without the transform, a camera-to-transducer document made
// with another camera (its camera record differs from the intrinsics), and
// (CheckImageSize) frames whose size is not the calibrated imager's.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>

#include "libcal/camera/lens_model.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench::track_needle {

class CalibrationRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct UltrasoundImageCalibration {
  RigidTransform T_transducer_image;
  double spacing_u_mm = 0, spacing_v_mm = 0;  // image frame: pixel (u, v) = (u s_u, v s_v, 0)
};

struct TrackerCalibration {
  LensModel lens;
  std::string camera_source;  // what the intrinsics file is, for the log
  RigidTransform T_transducer_camera;
  std::optional<UltrasoundImageCalibration> ultrasound;
};

struct CalibrationPaths {
  std::string camera;
  std::string camera_to_transducer;
  std::string image_to_transducer;  // empty: none
};

// The camera alone (for --sensitivity): its lens model and what the file
// is. Throws CalibrationRefused naming the file.
std::pair<LensModel, std::string> LoadCameraIntrinsics(const std::string& path);

// Throws CalibrationRefused naming the file and the reason.
TrackerCalibration LoadTrackerCalibration(const CalibrationPaths& paths);

// Throws CalibrationRefused if a width x height frame (from source) is not
// the calibrated imager.
void CheckImageSize(const TrackerCalibration& calibration, int width, int height, const std::string& source);

// The shared object that provides the calibration reader at run time
// (dladdr of ReadDocument): libcalbench_tracker.so.* when the package is
// used, for the log's header.
std::string CalibrationLibrary();

}  // namespace calbench::track_needle
