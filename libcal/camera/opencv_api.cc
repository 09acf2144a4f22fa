#include "libcal/camera/opencv_api.h"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <new>

#include "libcal/camera/image_header.h"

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
  const std::optional<ImageHeaderSize> header = ReadImageHeaderSize(path);
  if (!header) {
    throw ImageFileError(path + ": cannot be read as an image (missing, unreadable, truncated, or "
                                "not PNG, JPEG, BMP, TIFF, PNM or WebP)");
  }
  if (const std::string why = ImageSizeRefusal(header->width, header->height); !why.empty()) {
    throw ImageFileError(path + ": its " + header->format + " header " + why);
  }
  cv::Mat m;
  try {
    m = cv::imread(path, cv::IMREAD_GRAYSCALE);
  } catch (const cv::Exception& e) {
    throw ImageFileError(path + ": cannot be decoded (" + e.what() + ")");
  } catch (const std::bad_alloc&) {
    throw ImageFileError(path + ": cannot be decoded (out of memory)");
  }
  if (m.empty()) {
    throw ImageFileError(path + ": cannot be decoded as " + header->format +
                         " (corrupt or truncated)");
  }
  if (const std::string why = ImageSizeRefusal(m.cols, m.rows); !why.empty()) {
    throw ImageFileError(path + ": decoded to " + why);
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

namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

const cv::TermCriteria kSubPixCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 50, 1e-3);

// The classic detector behind its fast check, with its quad filter, on the
// image downscaled to at most kClassicSearchSide px; corners refined at
// full resolution.
std::optional<std::vector<cv::Point2f>> ClassicSearch(const cv::Mat& m, cv::Size pattern) {
  const double scale = std::min(1.0, double(kClassicSearchSide) / std::max(m.cols, m.rows));
  cv::Mat small = m;
  if (scale < 1) cv::resize(m, small, cv::Size(), scale, scale, cv::INTER_AREA);
  std::vector<cv::Point2f> corners;
  if (!cv::findChessboardCorners(small, pattern, corners,
                                 cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE |
                                     cv::CALIB_CB_FAST_CHECK | cv::CALIB_CB_FILTER_QUADS)) {
    return std::nullopt;
  }
  if (scale < 1) {
    // INTER_AREA maps pixel centres by (x + 0.5) / scale - 0.5.
    for (auto& p : corners) p = (p + cv::Point2f(0.5f, 0.5f)) / float(scale) - cv::Point2f(0.5f, 0.5f);
    const int half = std::max(2, int(std::lround(2.5 / scale)));
    cv::cornerSubPix(m, corners, cv::Size(half, half), cv::Size(-1, -1), kSubPixCriteria);
  }
  return corners;
}

}  // namespace

std::string ImageSearchRefusal(const ImageU8& image) {
  if (image.pixels.size() != std::size_t(std::max(0, image.width)) * std::size_t(std::max(0, image.height))) {
    return "image buffer does not match its size";
  }
  if (image.width < kMinSearchSide || image.height < kMinSearchSide) {
    return std::to_string(image.width) + " x " + std::to_string(image.height) +
           " px is too small to search for a target (at least " + std::to_string(kMinSearchSide) +
           " px each way)";
  }
  return ImageSizeRefusal(image.width, image.height);
}

std::string ChessboardSearchRefusal(const ImageU8& image, int cols, int rows) {
  if (cols <= 2 || rows <= 2) {
    return "a " + std::to_string(cols) + " x " + std::to_string(rows) +
           " chessboard cannot be searched (OpenCV needs more than 2 inner corners each way)";
  }
  return ImageSearchRefusal(image);
}

ChessboardSearch SearchChessboard(const ImageU8& image, int cols, int rows,
                                  const ChessboardSearchOptions& options) {
  const Clock::time_point t0 = Clock::now();
  ChessboardSearch out;
  out.refusal = ChessboardSearchRefusal(image, cols, rows);
  if (!out.refusal.empty()) return out;
  const cv::Mat m = View(image);
  const cv::Size pattern(cols, rows);
  // Each stage: name, call. The budget is checked before every stage but
  // the first.
  const auto sb = [&](int flags) -> std::optional<std::vector<cv::Point2f>> {
    std::vector<cv::Point2f> corners;
    // No CALIB_CB_ACCURACY: its upsampled sub-pixel pass triples the cost
    // and is superseded by the symmetric refinement DetectChessboard applies.
    // No CALIB_CB_EXHAUSTIVE: on a 10 x 7 board partly outside a 1920 x
    // 1080 view it ran for more than 8 minutes (without it: ~1 s).
    if (!cv::findChessboardCornersSB(m, pattern, corners, flags)) return std::nullopt;
    return corners;
  };
  struct Stage {
    const char* name;
    std::function<std::optional<std::vector<cv::Point2f>>()> run;
  };
  std::vector<Stage> stages;
  const Stage classic{"classic", [&] { return ClassicSearch(m, pattern); }};
  if (options.quick_first) stages.push_back(classic);
  // CALIB_CB_NORMALIZE_IMAGE (histogram equalisation first): without it SB
  // misses the board in some dim real photographs (opencv-stereo-right/right01.jpg).
  stages.push_back({"SB", [&] { return sb(cv::CALIB_CB_NORMALIZE_IMAGE); }});
  if (!options.quick_first) stages.push_back(classic);
  try {
    for (std::size_t k = 0; k < stages.size(); ++k) {
      if (k > 0 && SecondsSince(t0) >= options.budget_s) {
        out.budget_exceeded = true;
        break;
      }
      if (auto corners = stages[k].run()) {
        out.corners = ToEigen(*corners);
        out.locator = stages[k].name;
        break;
      }
    }
  } catch (const cv::Exception& e) {
    out.corners.reset();
    out.refusal = std::string("OpenCV failed on it (") + e.what() + ")";
  } catch (const std::bad_alloc&) {
    out.corners.reset();
    out.refusal = "out of memory while searching it";
  }
  out.seconds = SecondsSince(t0);
  return out;
}

std::optional<std::vector<Eigen::Vector2d>> FindChessboardCorners(const ImageU8& image,
                                                                  int cols, int rows) {
  return SearchChessboard(image, cols, rows).corners;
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

void LimitOpenCvThreads(int threads) { cv::setNumThreads(threads); }

double SharpnessScore(const ImageU8& image) {
  if (image.empty()) return 0;
  cv::Mat lap;
  cv::Scalar mean, stddev;
  try {
    cv::Laplacian(View(image), lap, CV_64F);
    cv::meanStdDev(lap, mean, stddev);
  } catch (const cv::Exception& e) {
    throw OpenCvError(std::string("Laplacian failed: ") + e.what());
  }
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
  try {
    cv::cornerSubPix(View(image), pts, cv::Size(half_window, half_window), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 100, 1e-4));
  } catch (const cv::Exception& e) {
    throw OpenCvError(std::string("cornerSubPix failed: ") + e.what());
  }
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
  if (image.empty()) return {};
  cv::Mat unit;
  try {
    View(image).convertTo(unit, CV_32F, 1.0 / 255.0);
    if (sigma > 0) {
      const int radius = std::max(1, int(std::ceil(3 * sigma)));
      cv::GaussianBlur(unit, unit, cv::Size(2 * radius + 1, 2 * radius + 1), sigma, sigma,
                       cv::BORDER_REPLICATE);
    }
  } catch (const cv::Exception& e) {
    throw OpenCvError(std::string("GaussianBlur failed: ") + e.what());
  }
  return std::vector<float>(unit.begin<float>(), unit.end<float>());
}

// ---- Appended for the mirror module (cal_mirror) ----

std::optional<std::vector<Eigen::Vector2d>> FindChessboardCornersQuick(const ImageU8& image,
                                                                       int cols, int rows) {
  if (!ChessboardSearchRefusal(image, cols, rows).empty()) return std::nullopt;
  try {
    if (auto corners = ClassicSearch(View(image), cv::Size(cols, rows))) return ToEigen(*corners);
  } catch (const cv::Exception&) {
  }
  return std::nullopt;
}

// ---- Appended for the chain module (cal_chain) ----

RobotWorldHandEye CalibrateRobotWorldHandEyeOpenCv(std::span<const RigidTransform> A,
                                                   std::span<const RigidTransform> B,
                                                   RobotWorldHandEyeMethod method) {
  if (A.size() != B.size() || A.size() < 3)
    throw OpenCvError("calibrateRobotWorldHandEye needs at least 3 pose pairs, got " +
                      std::to_string(std::min(A.size(), B.size())));
  const auto to_cv = [](std::span<const RigidTransform> poses, std::vector<cv::Mat>& R,
                        std::vector<cv::Mat>& t) {
    for (const RigidTransform& T : poses) {
      cv::Mat r(3, 3, CV_64F), v(3, 1, CV_64F);
      for (int i = 0; i < 3; ++i) {
        for (int j = 0; j < 3; ++j) r.at<double>(i, j) = T.rotation()(i, j);
        v.at<double>(i) = T.translation()(i);
      }
      R.push_back(r);
      t.push_back(v);
    }
  };
  std::vector<cv::Mat> RA, tA, RB, tB;
  to_cv(A, RA, tA);
  to_cv(B, RB, tB);
  cv::Mat RX, tX, RZ, tZ;
  try {
    cv::calibrateRobotWorldHandEye(RA, tA, RB, tB, RX, tX, RZ, tZ,
                                   method == RobotWorldHandEyeMethod::kLi
                                       ? cv::CALIB_ROBOT_WORLD_HAND_EYE_LI
                                       : cv::CALIB_ROBOT_WORLD_HAND_EYE_SHAH);
  } catch (const cv::Exception& e) {
    throw OpenCvError(std::string("calibrateRobotWorldHandEye failed: ") + e.what());
  }
  const auto from_cv = [](const cv::Mat& R, const cv::Mat& t) {
    Eigen::Matrix3d r;
    Eigen::Vector3d v;
    for (int i = 0; i < 3; ++i) {
      for (int j = 0; j < 3; ++j) r(i, j) = R.at<double>(i, j);
      v(i) = t.at<double>(i);
    }
    return RigidTransform(ProjectToSO3(r), v);
  };
  return {from_cv(RX, tX), from_cv(RZ, tZ)};
}

}  // namespace calbench

namespace calbench {

// ---- Appended for the needle tracker (cal_needle) ----

std::vector<HoughLine> CannyHoughLines(const ImageU8& image, double low, double high, int downscale,
                                       int min_votes, int max_lines) {
  std::vector<HoughLine> out;
  if (!ImageSearchRefusal(image).empty() || downscale < 1 || max_lines <= 0) return out;
  try {
    cv::Mat small = View(image);
    if (downscale > 1) {
      cv::resize(View(image), small, cv::Size(image.width / downscale, image.height / downscale), 0,
                 0, cv::INTER_AREA);
    }
    cv::Mat edges;
    cv::Canny(small, edges, low, high, 3);
    std::vector<cv::Vec3f> lines;  // rho, theta, votes
    cv::HoughLines(edges, lines, 1, CV_PI / 180, std::max(1, min_votes));
    const double s = double(downscale);
    for (const cv::Vec3f& l : lines) {
      if (int(out.size()) >= max_lines) break;
      // A pixel centre x_small = (x + 0.5) / s - 0.5 in the small image.
      const double c = std::cos(l[1]), sn = std::sin(l[1]);
      const double rho = s * (l[0] + 0.5 * (c + sn)) - 0.5 * (c + sn);
      out.push_back({rho, double(l[1]), int(std::lround(l[2]))});
    }
  } catch (const cv::Exception& e) {
    throw OpenCvError(std::string("CannyHoughLines: ") + e.what());
  }
  return out;
}

}  // namespace calbench
