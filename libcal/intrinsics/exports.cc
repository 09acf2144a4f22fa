#include "libcal/intrinsics/exports.h"

#include <iomanip>
#include <sstream>

namespace calbench {
namespace {

std::string List(const std::vector<double>& v) {
  std::ostringstream s;
  s << std::setprecision(12) << '[';
  for (std::size_t i = 0; i < v.size(); ++i) s << (i ? ", " : "") << v[i];
  s << ']';
  return s.str();
}

void Matrix(std::ostringstream& s, const char* key, int rows, int cols,
            const std::vector<double>& data) {
  s << key << ":\n  rows: " << rows << "\n  cols: " << cols << "\n  data: " << List(data) << '\n';
}

}  // namespace

std::optional<std::vector<double>> OpenCvDistortion(const LensModel& model) {
  const std::vector<double>& in = model.intrinsics();
  const std::string& n = model.name();
  if (n == "LENSMODEL_PINHOLE") return std::vector<double>(5, 0.0);
  if (n == "LENSMODEL_OPENCV4" || n == "LENSMODEL_OPENCV5" || n == "LENSMODEL_OPENCV8") {
    return std::vector<double>(in.begin() + 4, in.end());
  }
  return std::nullopt;
}

std::optional<std::string> RosCameraInfoYaml(const LensModel& model, const std::string& camera_name) {
  auto d = OpenCvDistortion(model);
  if (!d) return std::nullopt;
  if (d->size() == 4) d->push_back(0.0);  // ROS plumb_bob always has k3
  const double fx = model.fx(), fy = model.fy(), cx = model.cx(), cy = model.cy();
  std::ostringstream s;
  s << std::setprecision(12);
  s << "image_width: " << model.imager().width << "\nimage_height: " << model.imager().height
    << "\ncamera_name: " << camera_name << '\n';
  Matrix(s, "camera_matrix", 3, 3, {fx, 0, cx, 0, fy, cy, 0, 0, 1});
  s << "distortion_model: " << (d->size() == 8 ? "rational_polynomial" : "plumb_bob") << '\n';
  Matrix(s, "distortion_coefficients", 1, int(d->size()), *d);
  Matrix(s, "rectification_matrix", 3, 3, {1, 0, 0, 0, 1, 0, 0, 0, 1});
  Matrix(s, "projection_matrix", 3, 4, {fx, 0, cx, 0, 0, fy, cy, 0, 0, 0, 1, 0});
  return s.str();
}

}  // namespace calbench
