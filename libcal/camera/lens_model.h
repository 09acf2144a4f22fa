// Camera lens models, as mrcal defines them. mrcal is called only from
// lens_model.cc (projection) and from the intrinsics solver's mrcal file, so
// an mrcal upgrade touches those two files.
//
// Conventions (mrcal's and OpenCV's): camera frame x right, y down, z
// forward; pixel (i, j) covers [i - 1/2, i + 1/2] x [j - 1/2, j + 1/2], i.e.
// pixel centres are at integer coordinates. Intrinsics are in mrcal's order:
// fx, fy, cx, cy, then the distortion parameters of the model.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace calbench {

struct ImagerSize {
  int width = 0;
  int height = 0;
};

class LensModel {
 public:
  // name: an mrcal lens-model name with its configuration, e.g.
  // "LENSMODEL_OPENCV5" or
  // "LENSMODEL_SPLINED_STEREOGRAPHIC_order=3_Nx=16_Ny=12_fov_x_deg=100".
  // Throws std::invalid_argument naming the model if the name is unknown or
  // the intrinsics vector has the wrong length.
  LensModel(const std::string& name, std::vector<double> intrinsics, ImagerSize imager);

  // Number of intrinsics the named model takes (4 core + distortions).
  static int NumIntrinsics(const std::string& name);
  // Whether the name (with configuration) is a model mrcal accepts.
  static bool IsValidName(const std::string& name);

  const std::string& name() const { return name_; }
  const std::vector<double>& intrinsics() const { return intrinsics_; }
  ImagerSize imager() const { return imager_; }
  double fx() const { return intrinsics_[0]; }
  double fy() const { return intrinsics_[1]; }
  double cx() const { return intrinsics_[2]; }
  double cy() const { return intrinsics_[3]; }

  // Pixel coordinates of camera-frame points.
  Eigen::Vector2d Project(const Eigen::Vector3d& p_camera) const;
  std::vector<Eigen::Vector2d> Project(std::span<const Eigen::Vector3d> p_camera) const;
  // Projection with its Jacobians: dq_dp (2x3 per point) and, if requested,
  // dq_dintrinsics (2 x NumIntrinsics per point, dense).
  Eigen::Vector2d Project(const Eigen::Vector3d& p_camera, Eigen::Matrix<double, 2, 3>* dq_dp,
                          Eigen::MatrixXd* dq_dintrinsics) const;

  // Unit-length viewing directions of pixels (camera frame). mrcal solves
  // this iteratively, so callers that unproject a whole imager should cache.
  // Throws std::runtime_error if mrcal cannot unproject (e.g. CAHVORE).
  std::vector<Eigen::Vector3d> Unproject(std::span<const Eigen::Vector2d> pixels) const;
  Eigen::Vector3d Unproject(const Eigen::Vector2d& pixel) const;

 private:
  struct Mrcal;  // mrcal's lens-model struct, kept out of this header
  std::shared_ptr<const Mrcal> mrcal_;
  std::string name_;
  std::vector<double> intrinsics_;
  ImagerSize imager_;
};

// The needle paper's camera (Najafi et al. 2015, Table 2): 1288x964,
// LENSMODEL_OPENCV5 with fx 1672.90, fy 1654.61, cx 679.87, cy 505.27,
// k = -0.231, 0.107, -0.001, 0.000, 0.000 (Bouguet's kc order k1 k2 p1 p2 k3
// is OpenCV's and mrcal's order).
LensModel NeedlePaperCamera();

}  // namespace calbench
