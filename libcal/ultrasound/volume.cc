#include "libcal/ultrasound/volume.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <utility>

#include "libcal/io/metaimage.h"

namespace calbench {

VolumeError::VolumeError(std::string source, std::string detail)
    : std::runtime_error(source + ": " + detail), source_(std::move(source)), detail_(std::move(detail)) {}

namespace {

void CheckGeometry(const std::array<int, 3>& size, const Eigen::Vector3d& spacing, const Eigen::Vector3d& origin,
                   const std::string& source) {
  static const char* const kAxes[] = {"x", "y", "z"};
  std::size_t count = 1;
  for (int a = 0; a < 3; ++a) {
    if (size[a] < 1 || size[a] > kMaxVolumeSide) {
      throw VolumeError(source, std::string("size along ") + kAxes[a] + " is " + std::to_string(size[a]) +
                                    ", expected 1 .. " + std::to_string(kMaxVolumeSide) + " voxels");
    }
    count *= std::size_t(size[a]);
    if (!(std::isfinite(spacing[a]) && spacing[a] > 0)) {
      throw VolumeError(source, std::string("spacing along ") + kAxes[a] + " is " + std::to_string(spacing[a]) +
                                    " mm, expected a finite positive number");
    }
    if (!std::isfinite(origin[a])) throw VolumeError(source, std::string("origin ") + kAxes[a] + " is not finite");
  }
  if (count > kMaxVolumeVoxels) {
    throw VolumeError(source, std::to_string(count) + " voxels, more than the limit of " +
                                  std::to_string(kMaxVolumeVoxels));
  }
}

}  // namespace

Volume Volume::Zeros(const std::array<int, 3>& size, const Eigen::Vector3d& spacing, const Eigen::Vector3d& origin,
                     const std::string& source) {
  CheckGeometry(size, spacing, origin, source);
  Volume volume;
  volume.size = size;
  volume.spacing = spacing;
  volume.origin = origin;
  volume.data.assign(volume.voxel_count(), 0.f);
  return volume;
}

void CheckVolume(const Volume& volume, const std::string& source) {
  CheckGeometry(volume.size, volume.spacing, volume.origin, source);
  if (volume.data.size() != volume.voxel_count()) {
    throw VolumeError(source, "holds " + std::to_string(volume.data.size()) + " values for " +
                                  std::to_string(volume.voxel_count()) + " voxels");
  }
}

bool Volume::Contains(const Eigen::Vector3d& p_im) const {
  const Eigen::Vector3d v = VoxelCoordinates(p_im);
  for (int a = 0; a < 3; ++a) {
    if (!(v[a] >= 0 && v[a] <= size[a] - 1)) return false;  // also false for NaN
  }
  return true;
}

float Volume::Sample(const Eigen::Vector3d& p_im) const {
  if (!Contains(p_im)) return 0.f;
  const Eigen::Vector3d v = VoxelCoordinates(p_im);
  int base[3];
  double frac[3];
  for (int a = 0; a < 3; ++a) {
    // The last voxel centre interpolates from the cell below it.
    base[a] = std::min(int(std::floor(v[a])), std::max(size[a] - 2, 0));
    frac[a] = v[a] - base[a];
  }
  double value = 0;
  for (int dk = 0; dk < 2; ++dk) {
    const double wk = dk ? frac[2] : 1 - frac[2];
    if (wk == 0) continue;
    for (int dj = 0; dj < 2; ++dj) {
      const double wj = dj ? frac[1] : 1 - frac[1];
      if (wj == 0) continue;
      for (int di = 0; di < 2; ++di) {
        const double wi = di ? frac[0] : 1 - frac[0];
        if (wi == 0) continue;
        value += wi * wj * wk * at(base[0] + di, base[1] + dj, base[2] + dk);
      }
    }
  }
  return float(value);
}

std::optional<Eigen::Vector3d> LineBoxEntry(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper,
                                            const Eigen::Vector3d& p, const Eigen::Vector3d& d) {
  if (!p.allFinite() || !d.allFinite() || d.squaredNorm() == 0) return std::nullopt;
  // Slab method: the line is inside the box for s in [s_in, s_out].
  double s_in = -std::numeric_limits<double>::infinity();
  double s_out = std::numeric_limits<double>::infinity();
  for (int a = 0; a < 3; ++a) {
    if (d[a] == 0) {
      if (p[a] < lower[a] || p[a] > upper[a]) return std::nullopt;
      continue;
    }
    double s0 = (lower[a] - p[a]) / d[a];
    double s1 = (upper[a] - p[a]) / d[a];
    if (s0 > s1) std::swap(s0, s1);
    s_in = std::max(s_in, s0);
    s_out = std::min(s_out, s1);
  }
  if (s_in > s_out) return std::nullopt;
  Eigen::Vector3d entry = p + s_in * d;
  // Exactly on the boundary despite rounding.
  return entry.cwiseMax(lower).cwiseMin(upper);
}

std::optional<Eigen::Vector3d> LineEntry(const Volume& volume, const Eigen::Vector3d& p_im,
                                         const Eigen::Vector3d& d_im) {
  return LineBoxEntry(volume.lower_corner(), volume.upper_corner(), p_im, d_im);
}

}  // namespace calbench

namespace calbench {

std::optional<RigidTransform> ShaftFrameA(const Volume& volume, const Eigen::Vector3d& apex_im,
                                          const Eigen::Vector3d& axis_point_im,
                                          const Eigen::Vector3d& axis_direction_im) {
  if (!axis_direction_im.allFinite() || axis_direction_im.norm() == 0 || !apex_im.allFinite()) return std::nullopt;
  const Eigen::Vector3d z = axis_direction_im.normalized();
  const std::optional<Eigen::Vector3d> origin = LineEntry(volume, axis_point_im, z);
  if (!origin) return std::nullopt;
  const Eigen::Vector3d to_apex = apex_im - *origin;
  const Eigen::Vector3d y_raw = to_apex - z * z.dot(to_apex);
  if (y_raw.norm() < 1e-6) return std::nullopt;
  const Eigen::Vector3d y = y_raw.normalized();
  Eigen::Matrix3d R;
  R.col(0) = y.cross(z);
  R.col(1) = y;
  R.col(2) = z;
  return RigidTransform(R, *origin);
}

RollShift MarkerRollShift(const RigidTransform& T_A_M) {
  const Eigen::Matrix3d& R = T_A_M.rotation();
  double theta = std::atan2(R(1, 0), R(0, 0));
  if (theta < 0) theta += 2 * std::numbers::pi;
  if (theta >= 2 * std::numbers::pi) theta = 0;
  return {theta, T_A_M.translation().z()};
}

RigidTransform MarkerTransformInA(double theta, double t) {
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix3d R;
  R << c, -s, 0, s, c, 0, 0, 0, 1;
  return RigidTransform(R, Eigen::Vector3d(0, 0, t));
}

}  // namespace calbench

namespace calbench {

Volume ReadVolumeFile(const std::string& path) {
  MetaImage image;
  try {
    image = ReadMetaImage(path);
  } catch (const MetaImageError& e) {
    // The MetaImage error already names the file (or its raw file).
    throw VolumeError(e.file(), (e.key().empty() ? "" : e.key() + ": ") + e.detail());
  }
  Volume volume;
  volume.size = image.dim_size;
  volume.spacing = image.spacing;
  volume.origin = image.offset;
  volume.data = std::move(image.data);
  CheckVolume(volume, path);
  return volume;
}

void WriteVolumeFile(const Volume& volume, const std::string& path, VolumeFileType type,
                     const WriteOptions& options, MetaCompression compression) {
  CheckVolume(volume, path);
  MetaImage image;
  image.ndims = 3;
  image.dim_size = volume.size;
  image.spacing = volume.spacing;
  image.offset = volume.origin;
  image.data = volume.data;
  try {
    WriteMetaImage(image, path, type == VolumeFileType::kUchar ? MetaElementType::kUchar : MetaElementType::kFloat,
                   options, compression);
  } catch (const MetaImageError& e) {
    throw VolumeError(e.file(), e.detail());
  }
}

}  // namespace calbench
