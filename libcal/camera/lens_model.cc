#include "libcal/camera/lens_model.h"

#include <stdexcept>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wpedantic"
extern "C" {
#include <mrcal.h>
}
#pragma GCC diagnostic pop

namespace calbench {

struct LensModel::Mrcal {
  mrcal_lensmodel_t lensmodel;
};

namespace {

bool ParseName(const std::string& name, mrcal_lensmodel_t* out) {
  return mrcal_lensmodel_from_name(out, name.c_str()) &&
         mrcal_lensmodel_type_is_valid(out->type);
}

mrcal_lensmodel_t ParseOrThrow(const std::string& name) {
  mrcal_lensmodel_t m;
  if (!ParseName(name, &m)) {
    throw std::invalid_argument("unknown lens model '" + name +
                                "' (expected an mrcal name such as LENSMODEL_OPENCV5)");
  }
  return m;
}

mrcal_point3_t ToMrcal(const Eigen::Vector3d& p) { return {{p.x(), p.y(), p.z()}}; }

}  // namespace

LensModel::LensModel(const std::string& name, std::vector<double> intrinsics, ImagerSize imager)
    : name_(name), intrinsics_(std::move(intrinsics)), imager_(imager) {
  auto m = std::make_shared<Mrcal>();
  m->lensmodel = ParseOrThrow(name);
  const int expected = mrcal_lensmodel_num_params(&m->lensmodel);
  if (int(intrinsics_.size()) != expected) {
    throw std::invalid_argument(name + " takes " + std::to_string(expected) +
                                " intrinsics, got " + std::to_string(intrinsics_.size()));
  }
  mrcal_ = std::move(m);
}

int LensModel::NumIntrinsics(const std::string& name) {
  const mrcal_lensmodel_t m = ParseOrThrow(name);
  return mrcal_lensmodel_num_params(&m);
}

bool LensModel::IsValidName(const std::string& name) {
  mrcal_lensmodel_t m;
  return ParseName(name, &m);
}

Eigen::Vector2d LensModel::Project(const Eigen::Vector3d& p_camera) const {
  return Project(p_camera, nullptr, nullptr);
}

std::vector<Eigen::Vector2d> LensModel::Project(std::span<const Eigen::Vector3d> p_camera) const {
  std::vector<mrcal_point3_t> p(p_camera.size());
  for (std::size_t i = 0; i < p.size(); ++i) p[i] = ToMrcal(p_camera[i]);
  std::vector<mrcal_point2_t> q(p.size());
  if (!mrcal_project(q.data(), nullptr, nullptr, p.data(), int(p.size()), &mrcal_->lensmodel,
                     intrinsics_.data())) {
    throw std::runtime_error("mrcal_project failed for " + name_);
  }
  std::vector<Eigen::Vector2d> out(q.size());
  for (std::size_t i = 0; i < q.size(); ++i) out[i] = {q[i].x, q[i].y};
  return out;
}

Eigen::Vector2d LensModel::Project(const Eigen::Vector3d& p_camera,
                                   Eigen::Matrix<double, 2, 3>* dq_dp,
                                   Eigen::MatrixXd* dq_dintrinsics) const {
  const mrcal_point3_t p = ToMrcal(p_camera);
  mrcal_point2_t q;
  mrcal_point3_t grad_p[2];
  const int n = int(intrinsics_.size());
  std::vector<double> grad_i(dq_dintrinsics ? std::size_t(2 * n) : 0);
  if (!mrcal_project(&q, dq_dp ? grad_p : nullptr, dq_dintrinsics ? grad_i.data() : nullptr, &p,
                     1, &mrcal_->lensmodel, intrinsics_.data())) {
    throw std::runtime_error("mrcal_project failed for " + name_);
  }
  if (dq_dp) {
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < 3; ++c) (*dq_dp)(r, c) = grad_p[r].xyz[c];
  }
  if (dq_dintrinsics) {
    dq_dintrinsics->resize(2, n);
    for (int r = 0; r < 2; ++r)
      for (int c = 0; c < n; ++c) (*dq_dintrinsics)(r, c) = grad_i[std::size_t(r * n + c)];
  }
  return {q.x, q.y};
}

std::vector<Eigen::Vector3d> LensModel::Unproject(std::span<const Eigen::Vector2d> pixels) const {
  std::vector<mrcal_point2_t> q(pixels.size());
  for (std::size_t i = 0; i < q.size(); ++i) q[i] = {{pixels[i].x(), pixels[i].y()}};
  std::vector<mrcal_point3_t> v(q.size());
  if (!mrcal_unproject(v.data(), q.data(), int(q.size()), &mrcal_->lensmodel,
                       intrinsics_.data())) {
    throw std::runtime_error("mrcal_unproject failed for " + name_);
  }
  std::vector<Eigen::Vector3d> out(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) {
    out[i] = Eigen::Vector3d(v[i].x, v[i].y, v[i].z).normalized();
  }
  return out;
}

Eigen::Vector3d LensModel::Unproject(const Eigen::Vector2d& pixel) const {
  return Unproject(std::span<const Eigen::Vector2d>(&pixel, 1)).front();
}

LensModel NeedlePaperCamera() {
  return LensModel("LENSMODEL_OPENCV5",
                   {1672.90, 1654.61, 679.87, 505.27, -0.231, 0.107, -0.001, 0.000, 0.000},
                   {1288, 964});
}

}  // namespace calbench
