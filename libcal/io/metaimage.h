// MetaImage files (ITK / VTK / 3-D Slicer; https://itk.org/Wiki/ITK/MetaIO):
// a text header of "Key = value" lines followed by the voxels, either inline
// (.mha, ElementDataFile = LOCAL) or in a separate raw file (.mhd +
// ElementDataFile = name.raw, relative to the header's folder).
//
// Supported: NDims 2 or 3 (a 2-D image is read as one slice), one channel
// (ElementNumberOfChannels 1), ElementType MET_UCHAR / MET_CHAR / MET_SHORT /
// MET_USHORT / MET_INT / MET_UINT / MET_FLOAT / MET_DOUBLE, either byte order
// (BinaryDataByteOrderMSB / ElementByteOrderMSB), ElementSpacing (or
// ElementSize), Offset (or Position / Origin), TransformMatrix (or
// Rotation / Orientation) only when it is the identity, CompressedData True
// (zlib, as ITK writes it) as well as raw data.
//
// Refused with a MetaImageError naming the file and the key: a missing or
// malformed required key (NDims, DimSize, ElementType, ElementDataFile, the
// last key of the header), an unsupported value (a rotated TransformMatrix:
// calbench's volumes are axis-aligned in the image frame, so the rotation
// would be silently lost; ElementDataFile LIST or a %d pattern; several
// channels), sizes beyond kMaxMetaImageVoxels (checked before anything is
// allocated), and data shorter than DimSize says (a truncated file) or a
// compressed stream that does not inflate to exactly that size.
#pragma once

#include <Eigen/Core>

#include <array>
#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/io/atomic_file.h"

namespace calbench {

// 2^28 voxels (1 GiB as float): far beyond any scanner's volume.
inline constexpr std::size_t kMaxMetaImageVoxels = std::size_t(1) << 28;

class MetaImageError : public std::runtime_error {
 public:
  // key "" when the error is not about one header key.
  MetaImageError(std::string file, std::string key, std::string detail);
  const std::string& file() const { return file_; }
  const std::string& key() const { return key_; }
  const std::string& detail() const { return detail_; }

 private:
  std::string file_;
  std::string key_;
  std::string detail_;
};

enum class MetaElementType { kUchar, kChar, kShort, kUshort, kInt, kUint, kFloat, kDouble };
// "MET_UCHAR", ...
const char* MetaElementTypeName(MetaElementType type);

struct MetaImage {
  std::array<int, 3> dim_size{1, 1, 1};               // x, y, z (z = 1 for a 2-D file)
  int ndims = 3;                                      // as in the file (2 or 3)
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();  // ElementSpacing, mm
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();   // Offset: centre of voxel (0, 0, 0)
  MetaElementType element_type = MetaElementType::kUchar;  // as stored in the file
  std::vector<float> data;                            // x fastest, converted to float
};

// Reads a .mha or .mhd file. Throws MetaImageError naming the file (the
// header's, or the raw file's for its own errors).
MetaImage ReadMetaImage(const std::string& path);

enum class MetaCompression { kNone, kZlib };

// Writes `image` as `type` (values rounded and clamped to the type's range
// for integer types), little-endian, uncompressed or zlib-compressed
// (CompressedData = True, as ITK and VTK write it): inline for a path ending
// in .mha, else a header plus `<stem>.raw` beside it (ElementDataFile is the
// raw file's name, so the pair may be moved together). Both files are
// written atomically (libcal/io/atomic_file.h; options.force to replace an
// existing file, which is kept as a backup). Throws MetaImageError for data
// that does not match dim_size, FileExistsError / FileWriteError otherwise.
void WriteMetaImage(const MetaImage& image, const std::string& path, MetaElementType type,
                    const WriteOptions& options = {}, MetaCompression compression = MetaCompression::kNone);

}  // namespace calbench
