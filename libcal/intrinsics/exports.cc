#include "libcal/intrinsics/exports.h"

#include <sys/mman.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <iomanip>
#include <sstream>
#include <stdexcept>

#include "libcal/intrinsics/mrcal_solver.h"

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

bool HasOpenCvEquivalent(const std::string& n) {
  return n == "LENSMODEL_PINHOLE" || n == "LENSMODEL_OPENCV4" || n == "LENSMODEL_OPENCV5" ||
         n == "LENSMODEL_OPENCV8";
}

std::optional<std::vector<double>> OpenCvDistortion(const LensModel& model) {
  const std::vector<double>& in = model.intrinsics();
  if (!HasOpenCvEquivalent(model.name())) return std::nullopt;
  if (model.name() == "LENSMODEL_PINHOLE") return std::vector<double>(5, 0.0);
  return std::vector<double>(in.begin() + 4, in.end());
}

std::string MrcalCameramodelText(const LensModel& model) {
  const int fd = ::memfd_create("cameramodel", MFD_CLOEXEC);
  if (fd < 0) throw std::runtime_error(std::string("memfd_create: ") + std::strerror(errno));
  std::string text;
  try {
    WriteMrcalCameramodel("/proc/self/fd/" + std::to_string(fd), model);
    char buffer[4096];
    ::lseek(fd, 0, SEEK_SET);
    for (ssize_t n; (n = ::read(fd, buffer, sizeof buffer)) > 0;) text.append(buffer, std::size_t(n));
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  if (text.empty()) throw std::runtime_error("mrcal wrote an empty .cameramodel");
  return text;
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
