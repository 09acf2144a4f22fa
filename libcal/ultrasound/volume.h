// A scan-converted 3-D ultrasound volume: echo intensity on a regular voxel
// grid in the image frame "im" of the marker paper (Stoll, Ren, Dupont 2012,
// Fig. 2): x lateral, y elevational, z depth (away from the probe face), mm.
//
// Voxel (i, j, k) is the point origin + (i sx, j sy, k sz) of im (its
// centre); data is x fastest: index i + size[0] (j + size[1] k). Intensity
// is the scanner's displayed grey level, 0 .. 255 (8-bit scanners), kept as
// float so that a filtered volume or a MET_FLOAT file fits the same type.
// Files: ReadVolumeFile / WriteVolumeFile (MetaImage) below.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/geometry/rigid_transform.h"
#include "libcal/io/atomic_file.h"
#include "libcal/io/metaimage.h"

namespace calbench {

// Bounds a volume is held to (a corrupt header must not allocate terabytes):
// 2^28 voxels is 1 GiB of floats, 270 times the paper's x4 volumes.
inline constexpr std::size_t kMaxVolumeVoxels = std::size_t(1) << 28;
inline constexpr int kMaxVolumeSide = 1 << 16;

// A volume could not be made, read or used. what() is "<source>: <detail>".
class VolumeError : public std::runtime_error {
 public:
  VolumeError(std::string source, std::string detail);
  const std::string& source() const { return source_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string source_;
  std::string detail_;
};

struct Volume {
  std::array<int, 3> size{0, 0, 0};                    // voxels along x, y, z
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();  // mm
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();   // centre of voxel (0, 0, 0) in im, mm
  std::vector<float> data;                            // size[0] size[1] size[2] values, x fastest

  // A volume of zeros. Throws VolumeError naming `source` for a side < 1 or
  // > kMaxVolumeSide, more than kMaxVolumeVoxels, or a spacing that is not
  // finite and positive.
  static Volume Zeros(const std::array<int, 3>& size, const Eigen::Vector3d& spacing,
                      const Eigen::Vector3d& origin, const std::string& source = "<volume>");

  std::size_t voxel_count() const {
    return std::size_t(size[0]) * std::size_t(size[1]) * std::size_t(size[2]);
  }
  std::size_t Index(int i, int j, int k) const {
    return std::size_t(i) + std::size_t(size[0]) * (std::size_t(j) + std::size_t(size[1]) * std::size_t(k));
  }
  bool InBounds(int i, int j, int k) const {
    return i >= 0 && j >= 0 && k >= 0 && i < size[0] && j < size[1] && k < size[2];
  }
  // No bounds check (as std::vector::operator[]).
  float at(int i, int j, int k) const { return data[Index(i, j, k)]; }
  float& at(int i, int j, int k) { return data[Index(i, j, k)]; }

  // The centre of voxel (i, j, k) in im (any integers, also outside).
  Eigen::Vector3d Position(int i, int j, int k) const {
    return origin + spacing.cwiseProduct(Eigen::Vector3d(i, j, k));
  }
  // Continuous voxel coordinates of an im point (Position's inverse).
  Eigen::Vector3d VoxelCoordinates(const Eigen::Vector3d& p_im) const {
    return (p_im - origin).cwiseQuotient(spacing);
  }
  // The box of voxel centres, [origin, origin + (size - 1) spacing]: where
  // Sample interpolates; the volume's boundary for frame A (LineEntry).
  Eigen::Vector3d lower_corner() const { return origin; }
  Eigen::Vector3d upper_corner() const {
    return origin + spacing.cwiseProduct(Eigen::Vector3d(size[0] - 1, size[1] - 1, size[2] - 1));
  }
  bool Contains(const Eigen::Vector3d& p_im) const;
  // Trilinear interpolation of the voxel values at an im point; 0 outside
  // the box of voxel centres (and for a non-finite point).
  float Sample(const Eigen::Vector3d& p_im) const;
};

// Throws VolumeError naming `source` if the volume breaks Volume's
// invariants (sides, bounds, spacing, data.size() == voxel_count(), finite
// origin). Readers and algorithms call it on volumes they did not make.
void CheckVolume(const Volume& volume, const std::string& source);

// Where the line p + s d (d need not be unit) enters the box of voxel
// centres going along +d: the point of smallest s on the line inside the
// box. nullopt if the line misses the box (or d is zero). This is how the
// marker paper places the origin of frame A: the shaft axis (d pointing to
// the instrument tip) meets "the known constant boundary of the scanned
// volume" where the shaft enters it.
std::optional<Eigen::Vector3d> LineEntry(const Volume& volume, const Eigen::Vector3d& p_im,
                                         const Eigen::Vector3d& d_im);
// The same for any axis-aligned box [lower, upper].
std::optional<Eigen::Vector3d> LineBoxEntry(const Eigen::Vector3d& lower, const Eigen::Vector3d& upper,
                                            const Eigen::Vector3d& p, const Eigen::Vector3d& d);

// The marker paper's frame A (Section II, Fig. 2) for a shaft axis through
// axis_point_im along axis_direction_im (pointing to the instrument tip):
// z_A the unit axis direction; y_A in the plane of z_A and the volume's apex,
// pointing from the axis towards the apex (the instrument's "top", facing
// the probe, is +y_A); x_A = y_A x z_A; origin where the axis enters the
// volume (LineEntry). nullopt if the axis misses the volume, the direction
// is zero or not finite, or the axis passes within 1e-6 mm of the apex.
std::optional<RigidTransform> ShaftFrameA(const Volume& volume, const Eigen::Vector3d& apex_im,
                                          const Eigen::Vector3d& axis_point_im,
                                          const Eigen::Vector3d& axis_direction_im);

// theta (wrapped to [0, 2 pi)) and t of T_A_M = (RotZ(theta), (0, 0, t))
// (eq. 1): the marker's roll about and shift along z_A. T_A_M's rotation
// off the z axis and its lateral offset are ignored (zero for a marker on
// the axis).
struct RollShift {
  double theta = 0;
  double t = 0;
};
RollShift MarkerRollShift(const RigidTransform& T_A_M);
RigidTransform MarkerTransformInA(double theta, double t);

// Volume files: MetaImage (.mha with the data inline, .mhd + .raw), read by
// libcal/io/metaimage.h; any supported element type is read as float, a
// 2-D image as one slice. Throws VolumeError naming the file (also for a
// MetaImageError, whose message it keeps). Writing stores MET_UCHAR (values
// rounded and clamped to 0 .. 255, the scanners' form) or MET_FLOAT (exact);
// options as WriteFileAtomically's (force to replace an existing file);
// compression kZlib stores CompressedData (zlib, as ITK and VTK write it).
enum class VolumeFileType { kUchar, kFloat };
Volume ReadVolumeFile(const std::string& path);
void WriteVolumeFile(const Volume& volume, const std::string& path, VolumeFileType type = VolumeFileType::kUchar,
                     const WriteOptions& options = {}, MetaCompression compression = MetaCompression::kNone);

}  // namespace calbench
