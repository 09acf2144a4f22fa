#include "rigs/tracking/needle_calibration.h"

#include <dlfcn.h>

#include <cmath>
#include <sstream>

#include "libcal/io/calibration_document.h"
#include "libcal/io/camera_model_reader.h"
#include "libcal/io/document_error.h"

namespace calbench::track_needle {

namespace {

[[noreturn]] void Refuse(const std::string& path, const std::string& reason) {
  throw CalibrationRefused(path + ": " + reason);
}

CalibrationDocument ReadKind(const std::string& path, DocumentKind kind, const std::string& what) {
  CalibrationDocument doc;
  try {
    doc = ReadDocument(path);
  } catch (const DocumentError& e) {
    throw CalibrationRefused(std::string(e.what()) + " (the " + what + " calibration)");
  }
  if (doc.kind != kind) {
    Refuse(path, "is a " + std::string(ToString(doc.kind)) + " document; give the " + what +
                     " calibration (kind " + std::string(ToString(kind)) + ")");
  }
  return doc;
}

// T_to_from, stored so or inverted; qualified transforms (@truth) skipped.
std::optional<RigidTransform> FindTransform(const CalibrationDocument& doc, const std::string& to,
                                            const std::string& from) {
  for (const NamedTransform& t : doc.transforms) {
    if (t.name.find('@') != std::string::npos) continue;
    if (t.to == to && t.from == from) return t.transform;
    if (t.to == from && t.from == to) return t.transform.inverse();
  }
  return std::nullopt;
}

bool SameIntrinsics(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size()) return false;
  for (size_t i = 0; i < a.size(); ++i) {
    if (std::abs(a[i] - b[i]) > 1e-9 * std::max(1.0, std::abs(a[i]))) return false;
  }
  return true;
}

std::string SizeText(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

// The camera-to-transducer calibration holds the camera it was made with;
// another camera's intrinsics would put the needle in the wrong place.
void CheckSameCamera(const CalibrationDocument& doc, const std::string& path, const CameraRecord& camera,
                     const std::string& camera_path) {
  for (const CameraRecord& c : doc.cameras) {
    if (c.frame != "camera") continue;
    if (c.imager_size != camera.imager_size) {
      Refuse(path, "was calibrated with a " + SizeText(c.imager_size[0], c.imager_size[1]) + " camera, but " +
                       camera_path + " is " + SizeText(camera.imager_size[0], camera.imager_size[1]) +
                       ": wrong camera; give the intrinsics it was made with, or recalibrate");
    }
    if (c.lensmodel != camera.lensmodel || !SameIntrinsics(c.intrinsics, camera.intrinsics)) {
      std::ostringstream s;
      s << "was calibrated with other intrinsics (" << c.lensmodel << ", fx " << c.intrinsics[0] << ") than "
        << camera_path << " (" << camera.lensmodel << ", fx " << camera.intrinsics[0]
        << "): wrong camera; give the intrinsics it was made with, or recalibrate the camera to the transducer";
      Refuse(path, s.str());
    }
  }
}

UltrasoundImageCalibration ReadUltrasound(const std::string& path) {
  const CalibrationDocument doc = ReadKind(path, DocumentKind::kImageToTransducer, "image-to-transducer");
  const std::optional<RigidTransform> T = FindTransform(doc, "transducer", "image");
  if (!T) Refuse(path, "has no transform between frames \"transducer\" and \"image\"");
  UltrasoundImageCalibration us{*T, 0, 0};
  const nlohmann::json& spacing = doc.results.value("pixel_spacing_mm", nlohmann::json::object());
  if (!spacing.contains("u") || !spacing.contains("v") || !spacing["u"].is_number() || !spacing["v"].is_number()) {
    Refuse(path, "has no results.pixel_spacing_mm {u, v}: the image pixel size is unknown");
  }
  us.spacing_u_mm = spacing["u"].get<double>();
  us.spacing_v_mm = spacing["v"].get<double>();
  if (!(us.spacing_u_mm > 0) || !(us.spacing_v_mm > 0)) Refuse(path, "has a non-positive pixel spacing");
  return us;
}

}  // namespace

namespace {

CameraModelFile ReadCamera(const std::string& path) {
  if (path.empty()) throw CalibrationRefused("no camera intrinsics given (--camera FILE)");
  try {
    return ReadCameraModel(path);
  } catch (const DocumentError& e) {
    throw CalibrationRefused(std::string(e.what()) + " (the camera intrinsics)");
  }
}

LensModel LensOf(const CameraRecord& c, const std::string& path) {
  try {
    return LensModel(c.lensmodel, c.intrinsics, ImagerSize{c.imager_size[0], c.imager_size[1]});
  } catch (const std::exception& e) {
    Refuse(path, e.what());
  }
}

}  // namespace

std::pair<LensModel, std::string> LoadCameraIntrinsics(const std::string& path) {
  const CameraModelFile camera = ReadCamera(path);
  return {LensOf(camera.camera, path), std::string(ToString(camera.format))};
}

TrackerCalibration LoadTrackerCalibration(const CalibrationPaths& paths) {
  const CameraModelFile camera = ReadCamera(paths.camera);
  if (paths.camera_to_transducer.empty()) {
    throw CalibrationRefused("no camera-to-transducer calibration given (--camera-to-transducer FILE)");
  }
  const CameraRecord& c = camera.camera;
  const LensModel lens = LensOf(c, paths.camera);

  const CalibrationDocument c2t =
      ReadKind(paths.camera_to_transducer, DocumentKind::kCameraToTransducer, "camera-to-transducer");
  const std::optional<RigidTransform> T = FindTransform(c2t, "transducer", "camera");
  if (!T) Refuse(paths.camera_to_transducer, "has no transform between frames \"camera\" and \"transducer\"");
  CheckSameCamera(c2t, paths.camera_to_transducer, c, paths.camera);

  TrackerCalibration out{lens, std::string(ToString(camera.format)), *T, std::nullopt};
  if (!paths.image_to_transducer.empty()) out.ultrasound = ReadUltrasound(paths.image_to_transducer);
  return out;
}

void CheckImageSize(const TrackerCalibration& calibration, int width, int height, const std::string& source) {
  const ImagerSize s = calibration.lens.imager();
  if (width != s.width || height != s.height) {
    Refuse(source, "is " + SizeText(width, height) + " but the camera is calibrated at " +
                       SizeText(s.width, s.height) + ": wrong camera or a resized image");
  }
}

std::string CalibrationLibrary() {
  Dl_info info{};
  CalibrationDocument (*reader)(const std::filesystem::path&) = &ReadDocument;
  if (dladdr(reinterpret_cast<void*>(reader), &info) == 0 || info.dli_fname == nullptr) return "unknown";
  return info.dli_fname;
}

}  // namespace calbench::track_needle
