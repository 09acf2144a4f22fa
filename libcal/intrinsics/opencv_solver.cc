#include "libcal/intrinsics/opencv_solver.h"

#include <cmath>

#include "libcal/camera/opencv_api.h"
#include "libcal/intrinsics/seed.h"

namespace calbench {
namespace {

// 0 for a model OpenCV's calibrateCamera does not have.
int NumDistortion(const std::string& lensmodel) {
  if (lensmodel == "LENSMODEL_OPENCV4") return 4;
  if (lensmodel == "LENSMODEL_OPENCV5") return 5;
  if (lensmodel == "LENSMODEL_OPENCV8") return 8;
  return 0;
}

}  // namespace

std::optional<std::string> WhyOpenCvCannotSolve(const std::string& lensmodel) {
  if (NumDistortion(lensmodel) > 0) return std::nullopt;
  return "--solver opencv supports LENSMODEL_OPENCV4, 5 and 8, not " + lensmodel;
}

IntrinsicsSolution SolveIntrinsicsOpenCv(const IntrinsicsProblem& problem,
                                         const IntrinsicsOptions& options) {
  if (const auto why = WhyOpenCvCannotSolve(options.lensmodel)) throw IntrinsicsError(*why);
  const int ndist = NumDistortion(options.lensmodel);
  const std::vector<int> views = UsableViews(problem, options);
  std::vector<std::vector<Eigen::Vector3d>> obj;
  std::vector<std::vector<Eigen::Vector2d>> img;
  for (int v : views) {
    const BoardDetection& d = problem.views[std::size_t(v)].detection;
    obj.emplace_back();
    img.emplace_back();
    for (std::size_t i = 0; i < d.pixels.size(); ++i) {
      if (!d.IsValid(i)) continue;
      obj.back().push_back(problem.target.points[i]);
      img.back().push_back(d.pixels[i]);
    }
  }
  // OpenCV's own initialisation needs whole, non-coplanar-in-image views;
  // seeding the focal length as the mrcal path does keeps partial views
  // (AprilGrids) usable.
  const double f = SeedFocal(problem, views, options);
  const auto c = CalibrateCameraOpenCv(obj, img, problem.imager.width, problem.imager.height, ndist, f);
  if (!c) throw IntrinsicsError("OpenCV calibrateCamera failed");
  IntrinsicsSolution sol;
  sol.solver = "opencv";
  std::vector<double> intrinsics{c->fx, c->fy, c->cx, c->cy};
  intrinsics.insert(intrinsics.end(), c->distortion.begin(), c->distortion.end());
  sol.model = LensModel(options.lensmodel, intrinsics, problem.imager);
  sol.used_views = views;
  sol.T_camera_target = c->T_camera_board;
  sol.rms_px = c->rms_px;
  for (std::size_t k = 0; k < views.size(); ++k) {
    double sum = 0;
    for (std::size_t i = 0; i < obj[k].size(); ++i) {
      sum += (sol.model.Project(c->T_camera_board[k] * obj[k][i]) - img[k][i]).squaredNorm();
    }
    sol.num_corners += int(obj[k].size());
    sol.view_rms_px.push_back(std::sqrt(sum / double(obj[k].size())));
    sol.view_outliers.push_back(0);
    sol.outlier.emplace_back(problem.target.points.size(), 0);
  }
  return sol;
}

}  // namespace calbench
