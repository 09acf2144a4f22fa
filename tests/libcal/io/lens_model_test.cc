#include "libcal/io/lens_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace calbench {
namespace {

TEST(LensModel, FixedModelCounts) {
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_PINHOLE"), 4);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_STEREOGRAPHIC"), 4);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_LONLAT"), 4);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_LATLON"), 4);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_OPENCV4"), 8);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_OPENCV5"), 9);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_OPENCV8"), 12);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_OPENCV12"), 16);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_CAHVOR"), 9);
}

TEST(LensModel, SplinedCountIsFourPlusTwoNxNy) {
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=30_Ny=20_fov_x_deg=170"),
            4 + 2 * 30 * 20);
  EXPECT_EQ(LensModelIntrinsicsCount("LENSMODEL_SPLINED_STEREOGRAPHIC_order=2_Nx=11_Ny=8_fov_x_deg=90"),
            4 + 2 * 11 * 8);
}

TEST(LensModel, RejectsUnknownAndMalformedNames) {
  for (const char* name : {
           "", "LENSMODEL_", "LENSMODEL_OPENCV", "LENSMODEL_OPENCV6", "lensmodel_opencv5",
           "LENSMODEL_OPENCV5 ", " LENSMODEL_OPENCV5", "OPENCV5", "LENSMODEL_CAHVORE_linearity=0.00",
           "LENSMODEL_SPLINED_STEREOGRAPHIC",
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=30_Ny=20",                  // no fov
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=4_Nx=30_Ny=20_fov_x_deg=170",    // order
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=0_Ny=20_fov_x_deg=170",     // Nx = 0
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=030_Ny=20_fov_x_deg=170",   // leading 0
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=-3_Ny=20_fov_x_deg=170",
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Ny=20_Nx=30_fov_x_deg=170",    // order of keys
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=30_Ny=20_fov_x_deg=170_",   // trailing
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=30_Ny=20_fov_x_deg=17.5",   // not integer
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=70000_Ny=20_fov_x_deg=170", // > uint16
           // 4 + 2 * 65535 * 65535 overflowed an int (undefined behaviour).
           "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=65535_Ny=65535_fov_x_deg=170",
       }) {
    EXPECT_EQ(LensModelIntrinsicsCount(name), std::nullopt) << '"' << name << '"';
  }
}

TEST(LensModel, DescriptionListsModels) {
  EXPECT_THAT(SupportedLensModelsDescription(), ::testing::HasSubstr("LENSMODEL_OPENCV8 (12)"));
}

}  // namespace
}  // namespace calbench

// The document reader keeps its own table of intrinsics counts, so that a
// tracker can validate files without linking mrcal. This guards the table
// against drifting from mrcal itself.
#include "libcal/camera/lens_model.h"

namespace calbench {
namespace {

TEST(LensModelTable, AgreesWithMrcal) {
  for (const char* name :
       {"LENSMODEL_PINHOLE", "LENSMODEL_STEREOGRAPHIC", "LENSMODEL_LONLAT", "LENSMODEL_LATLON",
        "LENSMODEL_OPENCV4", "LENSMODEL_OPENCV5", "LENSMODEL_OPENCV8", "LENSMODEL_OPENCV12",
        "LENSMODEL_CAHVOR", "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100",
        "LENSMODEL_SPLINED_STEREOGRAPHIC_order=2_Nx=30_Ny=20_fov_x_deg=150"}) {
    ASSERT_TRUE(LensModelIntrinsicsCount(name).has_value()) << name;
    EXPECT_EQ(*LensModelIntrinsicsCount(name), LensModel::NumIntrinsics(name)) << name;
  }
}

}  // namespace
}  // namespace calbench
