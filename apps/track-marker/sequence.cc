#include "apps/track-marker/sequence.h"

#include <glob.h>

#include <algorithm>
#include <cctype>

#include <Eigen/Geometry>

#include "libcal/marker/pose_filter.h"

namespace calbench::trackmarker {
namespace fs = std::filesystem;
namespace {

bool IsVolumeFile(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
  return ext == ".mha" || ext == ".mhd";
}

bool IsPattern(const std::string& arg) { return arg.find_first_of("*?[") != std::string::npos; }

std::vector<fs::path> Glob(const std::string& pattern) {
  glob_t g{};
  const int rc = ::glob(pattern.c_str(), 0, nullptr, &g);  // glob(3) sorts its matches
  std::vector<fs::path> out;
  if (rc == 0)
    for (std::size_t i = 0; i < g.gl_pathc; ++i)
      if (IsVolumeFile(g.gl_pathv[i]) && fs::is_regular_file(g.gl_pathv[i])) out.emplace_back(g.gl_pathv[i]);
  ::globfree(&g);
  return out;
}

}  // namespace

std::vector<fs::path> ListVolumeFiles(const std::vector<std::string>& args) {
  std::vector<fs::path> files;
  for (const std::string& arg : args) {
    std::vector<fs::path> found;
    if (fs::is_directory(arg)) {
      for (const fs::directory_entry& e : fs::directory_iterator(arg))
        if (e.is_regular_file() && IsVolumeFile(e.path())) found.push_back(e.path());
      std::sort(found.begin(), found.end());
      if (found.empty()) throw InputError("--volumes " + arg + ": the folder holds no .mha or .mhd file");
    } else if (fs::is_regular_file(arg)) {
      if (!IsVolumeFile(arg))
        throw InputError("--volumes " + arg + ": not a MetaImage volume (.mha or .mhd)");
      found.emplace_back(arg);
    } else if (IsPattern(arg)) {
      found = Glob(arg);
      if (found.empty()) throw InputError("--volumes " + arg + ": the pattern matches no .mha or .mhd file");
    } else {
      throw InputError("--volumes " + arg + ": no such file or folder");
    }
    files.insert(files.end(), found.begin(), found.end());
  }
  if (files.empty()) throw InputError("--volumes: no volume file given");
  return files;
}

RigidTransform TrajectoryPose(const Trajectory& tr, int k) {
  const double time = k / tr.rate_hz;
  Eigen::Vector3d p = tr.start_mm + time * tr.velocity_mm_s;
  if (tr.jump_at && k >= *tr.jump_at) p += tr.jump_mm;
  const Eigen::Vector3d z = ShaftDirection(tr.pitch_rad, tr.yaw_rad);
  if (tr.exit_at && k >= *tr.exit_at) p += tr.exit_advance_mm * z;
  // A frame with z along the shaft whose y points up towards the probe
  // (-depth) as far as the shaft allows, then the roll about z.
  const Eigen::Vector3d towards_probe(0, 0, -1);
  const Eigen::Vector3d y = (towards_probe - towards_probe.dot(z) * z).normalized();
  const Eigen::Vector3d x = y.cross(z);
  Eigen::Matrix3d R;
  R << x, y, z;
  const double roll = tr.roll_rad + time * tr.roll_rate_rad_s;
  return {R * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix(), p};
}

}  // namespace calbench::trackmarker
