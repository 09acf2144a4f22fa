// mrcal lens-model names and their intrinsics counts.
//
// Documents store the lens model as mrcal's own name string (for example
// "LENSMODEL_OPENCV5") and the intrinsics vector in mrcal's order, whose
// first four entries are always fx, fy, cx, cy. Knowing the count lets the
// reader reject a vector that belongs to another model before any projection
// code sees it.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace calbench {

// The number of intrinsics mrcal uses for lensmodel:
//
//   LENSMODEL_PINHOLE, _STEREOGRAPHIC, _LONLAT, _LATLON   4
//   LENSMODEL_OPENCV4                                      8
//   LENSMODEL_OPENCV5, LENSMODEL_CAHVOR                    9
//   LENSMODEL_OPENCV8                                     12
//   LENSMODEL_OPENCV12                                    16
//   LENSMODEL_SPLINED_STEREOGRAPHIC_order=O_Nx=X_Ny=Y_fov_x_deg=F
//                                                4 + 2*X*Y  (O is 2 or 3;
//                                                X, Y, F positive integers)
//
// Returns nullopt for any other string, including the configured models
// calbench does not support yet (CAHVORE), malformed spline configs and
// splines whose count would not fit an int.
std::optional<int> LensModelIntrinsicsCount(std::string_view lensmodel);

// A one-line list of the accepted names, for error messages.
std::string SupportedLensModelsDescription();

}  // namespace calbench
