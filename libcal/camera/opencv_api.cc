#include "libcal/camera/opencv_api.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace calbench {
namespace {

cv::Mat View(const ImageU8& image) {
  // OpenCV never writes through this header-only view.
  return cv::Mat(image.height, image.width, CV_8UC1,
                 const_cast<std::uint8_t*>(image.pixels.data()));
}

ImageU8 FromMat(const cv::Mat& grey) {
  ImageU8 out(grey.cols, grey.rows);
  for (int y = 0; y < grey.rows; ++y) {
    const auto* row = grey.ptr<std::uint8_t>(y);
    std::copy(row, row + grey.cols, out.pixels.begin() + std::ptrdiff_t(y) * grey.cols);
  }
  return out;
}

std::vector<Eigen::Vector2d> ToEigen(const std::vector<cv::Point2f>& pts) {
  std::vector<Eigen::Vector2d> out;
  out.reserve(pts.size());
  for (const auto& p : pts) out.emplace_back(p.x, p.y);
  return out;
}

}  // namespace

ImageU8 ReadImage(const std::string& path) {
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw ImageFileError(path + ": cannot be decoded (" + e.what() + ")");
  }
  if (m.empty()) {
    throw ImageFileError(path + ": cannot be read as an image (missing, unreadable or not an "
                                "image format OpenCV knows)");
  }
  return FromMat(m);
}

void WriteImage(const std::string& path, const ImageU8& image) {
  bool ok = false;
  try {
    ok = cv::imwrite(path, View(image));
  } catch (const cv::Exception& e) {
    throw ImageFileError(path + ": cannot be written (" + e.what() + ")");
  }
  if (!ok) throw ImageFileError(path + ": cannot be written (check the folder and extension)");
}

std::optional<std::vector<Eigen::Vector2d>> FindChessboardCorners(const ImageU8& image,
                                                                  int cols, int rows) {
  const cv::Mat m = View(image);
  const cv::Size pattern(cols, rows);
  std::vector<cv::Point2f> corners;
  if (cv::findChessboardCornersSB(m, pattern, corners,
                                  cv::CALIB_CB_EXHAUSTIVE | cv::CALIB_CB_ACCURACY)) {
    return ToEigen(corners);
  }
  corners.clear();
  if (!cv::findChessboardCorners(m, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE)) {
    return std::nullopt;
  }
  cv::cornerSubPix(m, corners, cv::Size(5, 5), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3));
  return ToEigen(corners);
}

std::optional<RigidTransform> SolvePnPNormalized(std::span<const Eigen::Vector3d> points_object,
                                                 std::span<const Eigen::Vector2d> normalized) {
  if (points_object.size() != normalized.size() || points_object.size() < 4) return std::nullopt;
  std::vector<cv::Point3d> obj;
  std::vector<cv::Point2d> img;
  for (std::size_t i = 0; i < points_object.size(); ++i) {
    obj.emplace_back(points_object[i].x(), points_object[i].y(), points_object[i].z());
    img.emplace_back(normalized[i].x(), normalized[i].y());
  }
  const cv::Mat K = cv::Mat::eye(3, 3, CV_64F);
  cv::Mat rvec, tvec;
  try {
    if (!cv::solvePnP(obj, img, K, cv::noArray(), rvec, tvec, false, cv::SOLVEPNP_SQPNP)) {
      return std::nullopt;
    }
    cv::solvePnPRefineLM(obj, img, K, cv::noArray(), rvec, tvec);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  return RigidTransform::FromRotationVector(
      {rvec.at<double>(0), rvec.at<double>(1), rvec.at<double>(2)},
      {tvec.at<double>(0), tvec.at<double>(1), tvec.at<double>(2)});
}

double SharpnessScore(const ImageU8& image) {
  cv::Mat lap;
  cv::Laplacian(View(image), lap, CV_64F);
  cv::Scalar mean, stddev;
  cv::meanStdDev(lap, mean, stddev);
  return stddev[0] * stddev[0];
}

}  // namespace calbench
