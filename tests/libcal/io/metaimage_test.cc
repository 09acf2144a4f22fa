#include "libcal/io/metaimage.h"

#include <gtest/gtest.h>
#include <vtkImageData.h>
#include <vtkMetaImageReader.h>
#include <vtkMetaImageWriter.h>
#include <vtkNew.h>
#include <zlib.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>

#include "tests/libcal/io/test_util.h"

namespace calbench {
namespace {

using testing::TempDir;

// A small anisotropic image whose every voxel differs: a wrong axis order,
// a transposition or an off-by-one shows in the values.
MetaImage Sample(int nx = 5, int ny = 4, int nz = 3) {
  MetaImage image;
  image.dim_size = {nx, ny, nz};
  image.spacing = {0.301, 0.386, 0.314};
  image.offset = {-19.1, -9.07, 0.5};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) image.data.push_back(float(i + 7 * j + 31 * k));
  return image;
}

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string Header(const std::string& dims, const std::string& type, const std::string& extra = "") {
  return "ObjectType = Image\nNDims = 3\nBinaryData = True\nBinaryDataByteOrderMSB = False\n" + extra +
         "ElementSpacing = 1 1 1\nDimSize = " + dims + "\nElementType = " + type + "\nElementDataFile = LOCAL\n";
}

// The error's file and key, checked together (a message must say where).
void ExpectError(const std::filesystem::path& path, const std::string& key, const std::string& fragment) {
  try {
    ReadMetaImage(path.string());
    ADD_FAILURE() << "no error for " << path;
  } catch (const MetaImageError& e) {
    EXPECT_EQ(e.key(), key) << e.what();
    EXPECT_NE(std::string(e.what()).find(path.filename().string()), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(fragment), std::string::npos) << e.what();
  }
}

TEST(MetaImageTest, RoundTripsEveryLayoutAndType) {
  TempDir dir;
  const MetaImage image = Sample();
  for (const char* name : {"v.mha", "v.mhd"}) {
    for (MetaElementType type : {MetaElementType::kUchar, MetaElementType::kShort, MetaElementType::kFloat,
                                 MetaElementType::kDouble}) {
      const std::filesystem::path path = dir / (std::string(MetaElementTypeName(type)) + name);
      WriteMetaImage(image, path.string(), type);
      const MetaImage back = ReadMetaImage(path.string());
      EXPECT_EQ(back.dim_size, image.dim_size);
      EXPECT_EQ(back.element_type, type);
      EXPECT_EQ(back.spacing, image.spacing);  // shortest round-trip text: exact
      EXPECT_EQ(back.offset, image.offset);
      EXPECT_EQ(back.data, image.data) << path;  // integers up to 123 are exact in every type
    }
  }
  // .mhd keeps its data beside it, named in the header.
  EXPECT_TRUE(std::filesystem::exists(dir / "MET_UCHARv.raw"));
  EXPECT_EQ(std::filesystem::file_size(dir / "MET_UCHARv.raw"), 60u);
}

TEST(MetaImageTest, UcharClampsAndRounds) {
  TempDir dir;
  MetaImage image = Sample(2, 2, 1);
  image.data = {-3.f, 12.4f, 12.6f, 300.f};
  WriteMetaImage(image, (dir / "c.mha").string(), MetaElementType::kUchar);
  EXPECT_EQ(ReadMetaImage((dir / "c.mha").string()).data, (std::vector<float>{0, 12, 13, 255}));
}

TEST(MetaImageTest, RefusesToReplaceAFileUnlessForced) {
  TempDir dir;
  const std::string path = (dir / "v.mha").string();
  WriteMetaImage(Sample(), path, MetaElementType::kUchar);
  EXPECT_THROW(WriteMetaImage(Sample(), path, MetaElementType::kUchar), FileExistsError);
  WriteOptions force;
  force.force = true;
  EXPECT_NO_THROW(WriteMetaImage(Sample(), path, MetaElementType::kFloat, force));
  EXPECT_EQ(ReadMetaImage(path).element_type, MetaElementType::kFloat);
}

// Compatibility with VTK (what 3-D Slicer and ParaView use): our file (raw
// and zlib-compressed) read by vtkMetaImageReader, VTK's file (raw and zlib-compressed) read by us.
TEST(MetaImageTest, VtkReadsOurFiles) {
  TempDir dir;
  const MetaImage image = Sample();
  for (const char* name : {"ours.mha", "ours.mhd", "ours-zlib.mha", "ours-zlib.mhd"}) {
    const std::string path = (dir / name).string();
    const bool zlib = std::string(name).find("zlib") != std::string::npos;
    WriteMetaImage(image, path, MetaElementType::kUchar, {}, zlib ? MetaCompression::kZlib : MetaCompression::kNone);
    if (zlib) {  // and we read it back, voxel for voxel
      const MetaImage back = ReadMetaImage(path);
      EXPECT_EQ(back.data, image.data) << name;
      EXPECT_EQ(back.offset, image.offset) << name;
      EXPECT_EQ(back.spacing, image.spacing) << name;
    }
    vtkNew<vtkMetaImageReader> reader;
    reader->SetFileName(path.c_str());
    reader->Update();
    vtkImageData* vtk = reader->GetOutput();
    int dims[3];
    vtk->GetDimensions(dims);
    ASSERT_EQ(dims[0], 5);
    ASSERT_EQ(dims[1], 4);
    ASSERT_EQ(dims[2], 3);
    double spacing[3], origin[3];
    vtk->GetSpacing(spacing);
    vtk->GetOrigin(origin);
    for (int a = 0; a < 3; ++a) {
      EXPECT_NEAR(spacing[a], image.spacing[a], 1e-12);
      EXPECT_NEAR(origin[a], image.offset[a], 1e-12);
    }
    EXPECT_EQ(vtk->GetScalarType(), VTK_UNSIGNED_CHAR);
    for (int k = 0; k < 3; ++k)
      for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 5; ++i)
          EXPECT_EQ(vtk->GetScalarComponentAsDouble(i, j, k, 0), i + 7 * j + 31 * k) << name;
  }
}

TEST(MetaImageTest, WeReadVtkFiles) {
  TempDir dir;
  vtkNew<vtkImageData> vtk;
  vtk->SetDimensions(6, 5, 4);
  vtk->SetSpacing(0.301, 0.386, 0.314);
  vtk->SetOrigin(1.5, -2.25, 3.0);
  vtk->AllocateScalars(VTK_SHORT, 1);
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 5; ++j)
      for (int i = 0; i < 6; ++i) vtk->SetScalarComponentFromDouble(i, j, k, 0, 100 * k - 13 * j + i - 50);
  for (const bool compress : {false, true}) {
    const std::string header = (dir / (compress ? "vtk-z.mhd" : "vtk.mhd")).string();
    const std::string raw = (dir / (compress ? "vtk-z.zraw" : "vtk.raw")).string();
    vtkNew<vtkMetaImageWriter> writer;
    writer->SetInputData(vtk);
    writer->SetFileName(header.c_str());
    writer->SetRAWFileName(raw.c_str());
    writer->SetCompression(compress);
    writer->Write();
    const MetaImage ours = ReadMetaImage(header);
    ASSERT_EQ(ours.dim_size, (std::array<int, 3>{6, 5, 4}));
    EXPECT_EQ(ours.element_type, MetaElementType::kShort);
    // VTK's MetaIO prints the spacing in single precision (~1e-8 mm off).
    EXPECT_NEAR((ours.spacing - Eigen::Vector3d(0.301, 0.386, 0.314)).norm(), 0, 1e-6);
    EXPECT_NEAR((ours.offset - Eigen::Vector3d(1.5, -2.25, 3.0)).norm(), 0, 1e-6);
    std::size_t n = 0;
    for (int k = 0; k < 4; ++k)
      for (int j = 0; j < 5; ++j)
        for (int i = 0; i < 6; ++i) EXPECT_EQ(ours.data[n++], 100 * k - 13 * j + i - 50) << (compress ? "zlib" : "raw");
  }
}

TEST(MetaImageTest, ReadsBigEndianAndCompressedInlineData) {
  TempDir dir;
  // Two big-endian shorts: 0x0102 = 258 and 0xFFFE = -2.
  WriteText(dir / "msb.mha", Header("2 1 1", "MET_SHORT").replace(
                                 Header("2 1 1", "MET_SHORT").find("MSB = False"), 11, "MSB = True") +
                                 std::string("\x01\x02\xFF\xFE", 4));
  EXPECT_EQ(ReadMetaImage((dir / "msb.mha").string()).data, (std::vector<float>{258, -2}));

  const std::string voxels(1000, '\x07');
  uLongf size = compressBound(uLong(voxels.size()));
  std::string packed(size, '\0');
  ASSERT_EQ(compress(reinterpret_cast<Bytef*>(packed.data()), &size, reinterpret_cast<const Bytef*>(voxels.data()),
                     uLong(voxels.size())),
            Z_OK);
  packed.resize(size);
  WriteText(dir / "z.mha", Header("10 10 10", "MET_UCHAR", "CompressedData = True\n") + packed);
  const MetaImage z = ReadMetaImage((dir / "z.mha").string());
  ASSERT_EQ(z.data.size(), 1000u);
  EXPECT_EQ(z.data.front(), 7.f);
  EXPECT_EQ(z.data.back(), 7.f);
  // The same stream cut short is refused, not read as zeros.
  WriteText(dir / "zcut.mha",
            Header("10 10 10", "MET_UCHAR", "CompressedData = True\n") + packed.substr(0, packed.size() / 2));
  ExpectError(dir / "zcut.mha", "CompressedData", "");
}

TEST(MetaImageTest, BadFilesAreNamedErrors) {
  TempDir dir;
  // A header claiming 10^12 voxels over 4 bytes: refused before allocating.
  WriteText(dir / "huge.mha", Header("10000 10000 10000", "MET_UCHAR") + "abcd");
  ExpectError(dir / "huge.mha", "DimSize", "more than");
  WriteText(dir / "trunc.mha", Header("4 4 4", "MET_FLOAT") + std::string(100, '\0'));
  ExpectError(dir / "trunc.mha", "", "truncated: 100 bytes, expected 256");
  WriteText(dir / "nodata.mha", "ObjectType = Image\nNDims = 3\nDimSize = 2 2 2\n");
  ExpectError(dir / "nodata.mha", "ElementDataFile", "missing");
  WriteText(dir / "nodims.mha", "NDims = 3\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n");
  ExpectError(dir / "nodims.mha", "DimSize", "missing");
  WriteText(dir / "dims2.mha", Header("4 4", "MET_UCHAR"));
  ExpectError(dir / "dims2.mha", "DimSize", "expected 3");
  WriteText(dir / "type.mha", Header("1 1 1", "MET_LONG_LONG") + "12345678");
  ExpectError(dir / "type.mha", "ElementType", "not supported");
  WriteText(dir / "rot.mha", Header("1 1 1", "MET_UCHAR", "TransformMatrix = 0 1 0 -1 0 0 0 0 1\n") + "x");
  ExpectError(dir / "rot.mha", "TransformMatrix", "not the identity");
  WriteText(dir / "nan.mha", Header("1 1 1", "MET_UCHAR", "Offset = 0 nan 0\n") + "x");
  ExpectError(dir / "nan.mha", "Offset", "not a finite number");
  WriteText(dir / "list.mhd", "NDims = 3\nDimSize = 1 1 2\nElementType = MET_UCHAR\nElementDataFile = LIST\n");
  ExpectError(dir / "list.mhd", "ElementDataFile", "not supported");
  WriteText(dir / "binary.mha", std::string("\x89PNG\r\n\x1a\n", 8) + std::string(64, '\0'));
  EXPECT_THROW(ReadMetaImage((dir / "binary.mha").string()), MetaImageError);
  // A header naming a raw file that is not there names the raw file.
  WriteText(dir / "lost.mhd", "NDims = 3\nDimSize = 2 2 2\nElementType = MET_UCHAR\nElementDataFile = lost.raw\n");
  try {
    ReadMetaImage((dir / "lost.mhd").string());
    ADD_FAILURE();
  } catch (const MetaImageError& e) {
    EXPECT_NE(e.file().find("lost.raw"), std::string::npos) << e.what();
  }
  EXPECT_THROW(ReadMetaImage((dir / "absent.mha").string()), MetaImageError);
  EXPECT_THROW(ReadMetaImage(dir.path().string()), MetaImageError);
}

TEST(MetaImageTest, ReadsATwoDimensionalImageAsOneSlice) {
  TempDir dir;
  WriteText(dir / "slice.mha",
            "NDims = 2\nElementSpacing = 0.5 0.25\nOffset = 1 2\nDimSize = 3 2\nElementType = MET_UCHAR\n"
            "ElementDataFile = LOCAL\n" +
                std::string("\x01\x02\x03\x04\x05\x06", 6));
  const MetaImage image = ReadMetaImage((dir / "slice.mha").string());
  EXPECT_EQ(image.ndims, 2);
  EXPECT_EQ(image.dim_size, (std::array<int, 3>{3, 2, 1}));
  EXPECT_EQ(image.spacing, Eigen::Vector3d(0.5, 0.25, 1));
  EXPECT_EQ(image.offset, Eigen::Vector3d(1, 2, 0));
  EXPECT_EQ(image.data, (std::vector<float>{1, 2, 3, 4, 5, 6}));
}

}  // namespace
}  // namespace calbench
