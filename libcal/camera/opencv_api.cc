#include "libcal/camera/opencv_api.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>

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
  // No CALIB_CB_ACCURACY: its upsampled sub-pixel pass triples the cost
  // (~0.9 s vs ~0.3 s per 1288 x 964 frame) and is superseded by the
  // symmetric refinement that DetectChessboard applies to these corners.
  if (cv::findChessboardCornersSB(m, pattern, corners, cv::CALIB_CB_EXHAUSTIVE)) {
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

// ---- Appended for the intrinsics module (cal_intrinsics) ----

void RefineCorners(const ImageU8& image, int half_window, std::vector<Eigen::Vector2d>* corners) {
  if (corners->empty()) return;
  std::vector<cv::Point2f> pts;
  std::vector<std::size_t> index;
  const double margin = half_window + 1;
  for (std::size_t i = 0; i < corners->size(); ++i) {
    const auto& c = (*corners)[i];
    if (c.x() < margin || c.y() < margin || c.x() > image.width - 1 - margin ||
        c.y() > image.height - 1 - margin) {
      continue;
    }
    pts.emplace_back(float(c.x()), float(c.y()));
    index.push_back(i);
  }
  if (pts.empty()) return;
  cv::cornerSubPix(View(image), pts, cv::Size(half_window, half_window), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  for (std::size_t k = 0; k < pts.size(); ++k) (*corners)[index[k]] = {pts[k].x, pts[k].y};
}

std::optional<OpenCvCalibration> CalibrateCameraOpenCv(
    const std::vector<std::vector<Eigen::Vector3d>>& object_points,
    const std::vector<std::vector<Eigen::Vector2d>>& image_points, int width, int height,
    int num_distortion, double focal_guess) {
  if (object_points.size() != image_points.size() || object_points.empty()) return std::nullopt;
  std::vector<std::vector<cv::Point3f>> obj(object_points.size());
  std::vector<std::vector<cv::Point2f>> img(image_points.size());
  for (std::size_t v = 0; v < obj.size(); ++v) {
    if (object_points[v].size() != image_points[v].size()) return std::nullopt;
    for (const auto& p : object_points[v]) obj[v].emplace_back(float(p.x()), float(p.y()), float(p.z()));
    for (const auto& q : image_points[v]) img[v].emplace_back(float(q.x()), float(q.y()));
  }
  int flags = 0;
  if (num_distortion == 4) flags |= cv::CALIB_FIX_K3;
  else if (num_distortion == 8) flags |= cv::CALIB_RATIONAL_MODEL;
  else if (num_distortion != 5) return std::nullopt;
  cv::Mat K = cv::Mat::eye(3, 3, CV_64F), dist;
  if (focal_guess > 0) {
    K.at<double>(0, 0) = K.at<double>(1, 1) = focal_guess;
    K.at<double>(0, 2) = (width - 1) / 2.0;
    K.at<double>(1, 2) = (height - 1) / 2.0;
    flags |= cv::CALIB_USE_INTRINSIC_GUESS;
  }
  std::vector<cv::Mat> rvecs, tvecs;
  OpenCvCalibration out;
  try {
    out.rms_px = cv::calibrateCamera(obj, img, cv::Size(width, height), K, dist, rvecs, tvecs,
                                     flags);
  } catch (const cv::Exception&) {
    return std::nullopt;
  }
  out.fx = K.at<double>(0, 0);
  out.fy = K.at<double>(1, 1);
  out.cx = K.at<double>(0, 2);
  out.cy = K.at<double>(1, 2);
  for (int i = 0; i < num_distortion; ++i) out.distortion.push_back(dist.at<double>(i));
  for (std::size_t v = 0; v < rvecs.size(); ++v) {
    out.T_camera_board.push_back(RigidTransform::FromRotationVector(
        {rvecs[v].at<double>(0), rvecs[v].at<double>(1), rvecs[v].at<double>(2)},
        {tvecs[v].at<double>(0), tvecs[v].at<double>(1), tvecs[v].at<double>(2)}));
  }
  return out;
}

std::string OpenCvCalibrationYamlText(const OpenCvCalibrationYaml& c) {
  cv::FileStorage fs(".yaml", cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                                  cv::FileStorage::FORMAT_YAML);
  {
    const cv::Mat K = (cv::Mat_<double>(3, 3) << c.fx, 0, c.cx, 0, c.fy, c.cy, 0, 0, 1);
    cv::Mat dist(int(c.distortion.size()), 1, CV_64F);
    for (std::size_t i = 0; i < c.distortion.size(); ++i) dist.at<double>(int(i)) = c.distortion[i];
    fs << "calibration_time" << c.calibration_time;
    fs << "nr_of_frames" << c.nr_of_frames;
    fs << "image_width" << c.image_width << "image_height" << c.image_height;
    fs << "board_width" << c.board_width << "board_height" << c.board_height;
    fs << "square_size" << c.square_size;
    fs << "camera_matrix" << K << "distortion_coefficients" << dist;
    fs << "avg_reprojection_error" << c.avg_reprojection_error;
  }
  return fs.releaseAndGetString();
}

std::vector<Eigen::Vector2d> LargestRegionOutline(const std::vector<std::uint8_t>& mask, int cols,
                                                  int rows) {
  if (cols <= 0 || rows <= 0 || mask.size() != std::size_t(cols) * std::size_t(rows)) return {};
  cv::Mat m(rows, cols, CV_8UC1);
  for (int r = 0; r < rows; ++r)
    for (int col = 0; col < cols; ++col)
      m.at<std::uint8_t>(r, col) = mask[std::size_t(r) * std::size_t(cols) + std::size_t(col)] ? 255 : 0;
  std::vector<std::vector<cv::Point>> contours;
  cv::findContours(m, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE);
  std::vector<Eigen::Vector2d> out;
  double best = -1;
  for (const auto& contour : contours) {
    const double area = cv::contourArea(contour) + double(contour.size());
    if (area <= best) continue;
    best = area;
    out.clear();
    for (const auto& p : contour) out.emplace_back(p.x, p.y);
  }
  return out;
}

std::vector<float> GaussianSmoothedUnit(const ImageU8& image, double sigma) {
  cv::Mat unit;
  View(image).convertTo(unit, CV_32F, 1.0 / 255.0);
  if (sigma > 0) {
    const int radius = std::max(1, int(std::ceil(3 * sigma)));
    cv::GaussianBlur(unit, unit, cv::Size(2 * radius + 1, 2 * radius + 1), sigma, sigma,
                     cv::BORDER_REPLICATE);
  }
  return std::vector<float>(unit.begin<float>(), unit.end<float>());
}

// ---- Appended for the mirror module (cal_mirror) ----

std::optional<std::vector<Eigen::Vector2d>> FindChessboardCornersQuick(const ImageU8& image,
                                                                       int cols, int rows) {
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(View(image), cv::Size(cols, rows), corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE |
                                     cv::CALIB_CB_FAST_CHECK)) {
    return std::nullopt;
  }
  return ToEigen(corners);
}

}  // namespace calbench
