// Every OpenCV call in calbench goes through this file, so that an OpenCV
// upgrade (OpenCV 5) touches one place. Inputs and outputs are calbench and
// Eigen types; no OpenCV type appears in this header.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/camera/image.h"
#include "libcal/geometry/rigid_transform.h"

namespace calbench {

// An image file that cannot be read or written; the message names the file.
class ImageFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// OpenCV failed inside a wrapper below (an assertion on an input it cannot
// handle); the message says which call and why.
class OpenCvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Reads PNG, JPEG, BMP, TIFF, PNM or WebP, converted to 8-bit grey. The
// header is read first (image_header.h): a file of another format, or one
// declaring a size beyond kMaxImageSide / kMaxImagePixels (a decompression
// bomb), is refused before decoding, with an ImageFileError naming it.
ImageU8 ReadImage(const std::string& path);
// Writes by extension (.png recommended: lossless).
void WriteImage(const std::string& path, const ImageU8& image);

// ---- Chessboard search, bounded ----
//
// OpenCV's detectors cannot be interrupted, so every call is bounded by
// construction and the time budget is checked between the calls:
//  - images outside kMinSearchSide .. kMaxImageSide (image_header.h) are
//    refused, not searched (OpenCV asserts on 1 px images and needs
//    gigabytes on huge ones);
//  - findChessboardCornersSB runs without CALIB_CB_ACCURACY and without
//    CALIB_CB_EXHAUSTIVE: with it, a 10 x 7 board partly outside a
//    1920 x 1080 view kept it busy for more than 8 minutes; without it the
//    search is ~0.5-1 s at 1920 x 1080 whether or not a board is there;
//  - the classic findChessboardCorners always runs with
//    CALIB_CB_FAST_CHECK (without it, its quad search on a steep board
//    ran for minutes; with it, an image without a board-like pattern is
//    rejected in ~10-40 ms at 1920 x 1080) and CALIB_CB_FILTER_QUADS, on an
//    image downscaled to at most kClassicSearchSide px: its quad search
//    grows with the number of dark blobs, and on a board partly outside a
//    1920 x 1080 view (which passes the fast check) it took > 30 s at full
//    size, 1.6 s downscaled with the quad filter. Its corners are refined
//    back at full resolution.
// Every OpenCV exception becomes a refusal that says what failed.
inline constexpr int kMinSearchSide = 32;
inline constexpr int kClassicSearchSide = 1024;

struct ChessboardSearchOptions {
  // Wall time after which no further stage starts (a stage running then
  // still finishes: see above for their sizes). <= 0: only the first stage.
  double budget_s = 4.0;
  // Classic detector (downscaled, fast check) first: tens of ms when it
  // finds the board, for live views and mirror frames.
  bool quick_first = false;
};

struct ChessboardSearch {
  // Inner corners in OpenCV's order (row by row); nullopt if not found.
  std::optional<std::vector<Eigen::Vector2d>> corners;
  // Not found because the budget ran out before every stage had run.
  bool budget_exceeded = false;
  // Non-empty: the image was not searched, or OpenCV failed on it; why.
  std::string refusal;
  std::string locator;  // the stage that found the board: "SB" or "classic"
  double seconds = 0;
};

// Why an image cannot be searched for any target (a buffer that does not
// match its size, a side under kMinSearchSide, ImageSizeRefusal), or empty.
std::string ImageSearchRefusal(const ImageU8& image);

// Why an image cannot be searched for a cols x rows board, or empty.
std::string ChessboardSearchRefusal(const ImageU8& image, int cols, int rows);

// Inner corners of a chessboard with cols x rows inner corners: SB, then
// the classic detector (first if quick_first), each bounded as above. Callers refine further with RefineChessboardSaddles
// (saddle_refinement.h).
ChessboardSearch SearchChessboard(const ImageU8& image, int cols, int rows,
                                  const ChessboardSearchOptions& options = {});

// SearchChessboard's corners with the default budget; nullopt if not found
// or refused.
std::optional<std::vector<Eigen::Vector2d>> FindChessboardCorners(const ImageU8& image,
                                                                  int cols, int rows);

// Pose of an object from points in the object frame and their observations
// as normalised image coordinates (x/z, y/z: already undistorted through
// the lens model), by OpenCV's iterative PnP (SQPnP seed for >= 3 points).
// Returns T_camera_object, or nullopt if the solver fails.
std::optional<RigidTransform> SolvePnPNormalized(std::span<const Eigen::Vector3d> points_object,
                                                 std::span<const Eigen::Vector2d> normalized);

// OpenCV's own worker threads (cv::setNumThreads): 1 when the caller runs
// its own pool over images, so that the two do not oversubscribe the cores.
void LimitOpenCvThreads(int threads);

// Laplacian variance, a cheap sharpness score (higher = sharper) used to
// reject blurred views at the bench.
double SharpnessScore(const ImageU8& image);

// ---- Appended for the intrinsics module (cal_intrinsics) ----

// Sub-pixel corner refinement (cornerSubPix) in a (2 half_window + 1)^2
// search window; corners are updated in place. Needs corners at least
// half_window + 1 px inside the image (others are left unchanged). Throws
// OpenCvError if OpenCV fails.
void RefineCorners(const ImageU8& image, int half_window, std::vector<Eigen::Vector2d>* corners);

// OpenCV's calibrateCamera, the classic comparison solver. One entry of
// object_points / image_points per view (matching lengths per view).
// num_distortion selects OpenCV's model: 4 (k1 k2 p1 p2), 5 (+ k3) or 8
// (rational: + k4 k5 k6); the coefficients come back in OpenCV's order,
// which is mrcal's LENSMODEL_OPENCV4/5/8 order.
struct OpenCvCalibration {
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::vector<double> distortion;
  std::vector<RigidTransform> T_camera_board;  // per view
  double rms_px = 0;                           // OpenCV's RMS over all points
};
std::optional<OpenCvCalibration> CalibrateCameraOpenCv(
    const std::vector<std::vector<Eigen::Vector3d>>& object_points,
    const std::vector<std::vector<Eigen::Vector2d>>& image_points, int width, int height,
    int num_distortion, double focal_guess = 0);

// The calibration YAML of OpenCV's calibration sample (samples/cpp/
// calibration.cpp), produced by cv::FileStorage (in memory, so the caller
// writes it atomically) so that OpenCV programs read it back with the keys
// they expect.
struct OpenCvCalibrationYaml {
  std::string calibration_time;  // free text, e.g. ISO 8601 UTC
  int nr_of_frames = 0;
  int image_width = 0, image_height = 0;
  int board_width = 0, board_height = 0;
  double square_size = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  std::vector<double> distortion;
  double avg_reprojection_error = 0;
};
std::string OpenCvCalibrationYamlText(const OpenCvCalibrationYaml& c);

// The outline (pixel polygon, in grid-cell units: x = column, y = row) of
// the largest 8-connected region of non-zero cells of a cols x rows mask
// given row by row; empty if the mask is empty. Used for mrcal's
// valid-intrinsics region.
std::vector<Eigen::Vector2d> LargestRegionOutline(const std::vector<std::uint8_t>& mask, int cols,
                                                  int rows);

// The image scaled to 0..1 as float and smoothed by a Gaussian of sigma px
// (kernel radius ceil(3 sigma), edges replicated); sigma <= 0 only scales.
// Row-major, width * height.
std::vector<float> GaussianSmoothedUnit(const ImageU8& image, double sigma);

// ---- Appended for the mirror module (cal_mirror) ----

// OpenCV's classic findChessboardCorners only (adaptive threshold,
// normalised image, fast check, quad filter, downscaled as in
// SearchChessboard): an
// order of magnitude faster than FindChessboardCorners' SB search, for
// callers that refine with RefineCorners themselves. Same corner order;
// nullopt if the board is not found or the image is refused.
std::optional<std::vector<Eigen::Vector2d>> FindChessboardCornersQuick(const ImageU8& image,
                                                                       int cols, int rows);

// ---- Appended for the chain module (cal_chain) ----

// OpenCV's calibrateRobotWorldHandEye: X and Z of A_i X = Z B_i for n >= 3
// pose pairs, in calbench's T_a_b naming A_i = T_c_w(i), X = T_w_b,
// Z = T_c_g, B_i = T_g_b(i) (OpenCV's R_world2cam, R_base2world,
// R_gripper2cam, R_base2gripper). method: Shah (closed form, Kronecker
// product) or Li (simultaneous dual-quaternion-free linear solve). Throws
// OpenCvError if OpenCV fails (e.g. fewer than 3 pairs, degenerate motion).
enum class RobotWorldHandEyeMethod { kShah, kLi };
struct RobotWorldHandEye {
  RigidTransform X, Z;
};
RobotWorldHandEye CalibrateRobotWorldHandEyeOpenCv(std::span<const RigidTransform> A,
                                                   std::span<const RigidTransform> B,
                                                   RobotWorldHandEyeMethod method);

}  // namespace calbench

namespace calbench {

// ---- Appended for the needle tracker (cal_needle) ----

// A straight image line of OpenCV's Hough transform in normal form:
// x cos(theta) + y sin(theta) = rho (pixels of the full image), with its
// accumulator votes.
struct HoughLine {
  double rho = 0;
  double theta = 0;
  int votes = 0;
};

// Canny edges (hysteresis thresholds low / high, 3x3 Sobel) and the
// standard Hough transform (1 px, 1 degree; at most max_lines, strongest
// first, at least min_votes edge pixels of the downscaled image) on the
// image downscaled by an integer factor (area averaging; 1 = full size):
// Canny + Hough cost grows with the edge pixels, so a factor of 2 makes a
// first frame four times cheaper. Lines are returned in full-image
// pixels. Empty for an image ImageSearchRefusal refuses; OpenCvError if
// OpenCV fails.
std::vector<HoughLine> CannyHoughLines(const ImageU8& image, double low, double high, int downscale,
                                       int min_votes, int max_lines);

}  // namespace calbench
