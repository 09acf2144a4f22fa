#include "libcal/camera/saddle_refinement.h"

#include <Eigen/Cholesky>
#include <algorithm>
#include <array>
#include <cmath>
#include <functional>

#include "libcal/camera/opencv_api.h"
#include "libcal/geometry/homography.h"

namespace calbench {
namespace {

// The image in 0..1, smoothed by a Gaussian: the blur keeps the symmetry,
// and it makes edges smooth enough for bicubic interpolation. Unsmoothed,
// an edge is interpolated with an error that depends on its sub-pixel
// phase, which differs on the two sides of the corner (measured on the
// ray-traced twin, six views: 0.006-0.019 px RMS unsmoothed, 0.005-0.016 px
// with sigma = 1 px; what remains is mostly the renderer's own aliasing).
struct Smoothed {
  int width = 0, height = 0;
  std::vector<float> pixels;
  double at(int x, int y) const { return pixels[std::size_t(y) * std::size_t(width) + std::size_t(x)]; }
};

Smoothed Smooth(const ImageU8& image, double sigma) {
  return {image.width, image.height, GaussianSmoothedUnit(image, sigma)};
}

// Intensity (0..1) and its gradient at a sub-pixel position, by Catmull-Rom
// bicubic interpolation: smooth enough that Gauss-Newton steps do not
// stall on the kinks of bilinear interpolation, and its small ringing is
// itself point-symmetric.
struct Sampled {
  double value = 0;
  Eigen::Vector2d gradient = Eigen::Vector2d::Zero();
};

std::array<double, 4> CubicWeights(double f) {
  const double f2 = f * f, f3 = f2 * f;
  return {0.5 * (-f3 + 2 * f2 - f), 0.5 * (3 * f3 - 5 * f2 + 2), 0.5 * (-3 * f3 + 4 * f2 + f),
          0.5 * (f3 - f2)};
}

std::array<double, 4> CubicDerivativeWeights(double f) {
  const double f2 = f * f;
  return {0.5 * (-3 * f2 + 4 * f - 1), 0.5 * (9 * f2 - 10 * f), 0.5 * (-9 * f2 + 8 * f + 1),
          0.5 * (3 * f2 - 2 * f)};
}

bool InsideForBicubic(const Smoothed& image, const Eigen::Vector2d& p) {
  return p.x() >= 1 && p.y() >= 1 && p.x() < image.width - 2 && p.y() < image.height - 2;
}

Sampled SampleBicubic(const Smoothed& image, const Eigen::Vector2d& p) {
  const int ix = int(std::floor(p.x())), iy = int(std::floor(p.y()));
  const double fx = p.x() - ix, fy = p.y() - iy;
  const auto wx = CubicWeights(fx), wy = CubicWeights(fy);
  const auto dx = CubicDerivativeWeights(fx), dy = CubicDerivativeWeights(fy);
  Sampled s;
  for (int j = 0; j < 4; ++j) {
    double row = 0, row_dx = 0;
    for (int i = 0; i < 4; ++i) {
      const double v = image.at(ix - 1 + i, iy - 1 + j);
      row += wx[std::size_t(i)] * v;
      row_dx += dx[std::size_t(i)] * v;
    }
    s.value += wy[std::size_t(j)] * row;
    s.gradient.x() += wy[std::size_t(j)] * row_dx;
    s.gradient.y() += dy[std::size_t(j)] * row;
  }
  return s;
}

// One symmetric pair: the pixel offsets (from the corner) of pattern points
// s and -s, and the same offsets scaled to the window for the brightness
// gradient term.
struct SamplePair {
  Eigen::Vector2d plus, minus;
  Eigen::Vector2d plus_unit, minus_unit;
};

// Pattern offset (squares, from the corner) -> pixel.
using PatternToPixel = std::function<Eigen::Vector2d(const Eigen::Vector2d&)>;

struct Window {
  std::vector<SamplePair> pairs;
  double extent_px = 1;  // largest corner-to-window-corner distance
};

Window WindowPairs(const PatternToPixel& map, const Eigen::Vector2d& centre,
                   const SaddleRefinementOptions& o) {
  const double w = o.half_window_squares;
  double extent = 0;
  for (const Eigen::Vector2d& s : {Eigen::Vector2d(w, w), Eigen::Vector2d(-w, w),
                                  Eigen::Vector2d(w, -w), Eigen::Vector2d(-w, -w)}) {
    extent = std::max(extent, (map(s) - centre).norm());
  }
  const int n = std::clamp(int(std::ceil(2 * extent / o.sample_spacing_px)), 8, 64);
  Window window;
  window.extent_px = extent;
  // Cell-centred n x n grid: point k mirrors to point n*n-1-k; each pair once.
  for (int k = 0; k < n * n / 2; ++k) {
    const Eigen::Vector2d s(-w + (k % n + 0.5) * 2 * w / n, -w + (k / n + 0.5) * 2 * w / n);
    SamplePair p;
    p.plus = map(s) - centre;
    p.minus = map(-s) - centre;
    p.plus_unit = p.plus / extent;
    p.minus_unit = p.minus / extent;
    window.pairs.push_back(p);
  }
  return window;
}

double SquareSizePx(const PatternToPixel& map, const Eigen::Vector2d& centre) {
  return std::min((map({1, 0}) - centre).norm(), (map({0, 1}) - centre).norm());
}

std::optional<Eigen::Vector2d> RefineSaddleIn(const Smoothed& image, const PatternToPixel& map,
                                              const SaddleRefinementOptions& options) {
  const Eigen::Vector2d start = map(Eigen::Vector2d::Zero());
  const Window window = WindowPairs(map, start, options);
  // Unknowns: corner (x, y) and brightness gradient g, the image being
  // modelled as gain * symmetric, gain = 1 + g . (offset / extent). Our
  // own Gaussian smoothing S of such an image is exactly
  // gain * (S * symmetric) + sigma^2 grad(gain) . grad(S * symmetric)
  // for a linear gain: that second, odd term would shift the corner along
  // the gradient by sigma^2 |grad gain| (~0.002 px under cos^4
  // vignetting, the same for every view: it biased k1..k3 by 2.5 sigma),
  // so it is taken out with the same g.
  const double smoothing_term = options.smoothing_sigma_px * options.smoothing_sigma_px / window.extent_px;
  Eigen::Vector2d corner = start, g = Eigen::Vector2d::Zero();
  bool converged = false;
  for (int it = 0; it < options.max_iterations && !converged; ++it) {
    Eigen::Matrix4d JtJ = Eigen::Matrix4d::Zero();
    Eigen::Vector4d Jtr = Eigen::Vector4d::Zero();
    for (const SamplePair& p : window.pairs) {
      const Eigen::Vector2d xp = corner + p.plus, xm = corner + p.minus;
      if (!InsideForBicubic(image, xp) || !InsideForBicubic(image, xm)) return std::nullopt;
      const Sampled ip = SampleBicubic(image, xp), im = SampleBicubic(image, xm);
      const double wp = 1 - g.dot(p.plus_unit), wm = 1 - g.dot(p.minus_unit);
      const double r = ip.value * wp - im.value * wm - smoothing_term * g.dot(ip.gradient - im.gradient);
      Eigen::Vector4d J;
      J << ip.gradient * wp - im.gradient * wm,
          -ip.value * p.plus_unit + im.value * p.minus_unit - smoothing_term * (ip.gradient - im.gradient);
      JtJ += J * J.transpose();
      Jtr += J * r;
    }
    JtJ.diagonal() *= 1 + 1e-9;  // guards an exactly singular system (flat window)
    const Eigen::Vector4d step = -JtJ.ldlt().solve(Jtr);
    if (!step.allFinite()) return std::nullopt;
    Eigen::Vector2d dc = step.head<2>();
    if (dc.norm() > 0.5) dc *= 0.5 / dc.norm();  // trust region: half a pixel per step
    corner += dc;
    g += step.tail<2>();
    converged = dc.norm() < options.convergence_px;
  }
  if (!converged) return std::nullopt;
  if ((corner - start).norm() > 0.25 * SquareSizePx(map, start)) return std::nullopt;
  return corner;
}

// Quadratic map from pattern offsets (squares, this corner at the origin)
// to pixels, fitted by least squares to the 3 x 3 block of grid corners
// nearest to this one (centred on it away from the board's edge) and
// shifted so that the origin lands exactly on the corner's current
// position. Second order matters: lens distortion bends the grid, and a
// homography leaves that curvature, an even term that displaces the
// mirrored samples alike on both sides and so shifts the corner radially
// (over 20 simulated sessions it biased k1..k3 by ~2.5 sigma).
std::optional<PatternToPixel> LocalMap(const std::vector<Eigen::Vector2d>& corners, int cols,
                                       int rows, int c, int r) {
  if (cols < 3 || rows < 3) return std::nullopt;
  const int c0 = std::clamp(c - 1, 0, cols - 3), r0 = std::clamp(r - 1, 0, rows - 3);
  Eigen::Matrix<double, 9, 6> B;
  Eigen::Matrix<double, 9, 2> P;
  int n = 0;
  for (int rr = r0; rr < r0 + 3; ++rr) {
    for (int cc = c0; cc < c0 + 3; ++cc, ++n) {
      const double u = cc - c, v = rr - r;
      B.row(n) << 1, u, v, u * u, u * v, v * v;
      P.row(n) = corners[std::size_t(rr * cols + cc)].transpose();
    }
  }
  Eigen::Matrix<double, 6, 2> C = B.colPivHouseholderQr().solve(P);
  C.row(0) = corners[std::size_t(r * cols + c)].transpose();
  return [C](const Eigen::Vector2d& s) -> Eigen::Vector2d {
    Eigen::Matrix<double, 1, 6> b;
    b << 1, s.x(), s.y(), s.x() * s.x(), s.x() * s.y(), s.y() * s.y();
    return (b * C).transpose();
  };
}

}  // namespace

std::optional<Eigen::Vector2d> RefineSaddle(const ImageU8& image,
                                            const Eigen::Matrix3d& H_pixel_pattern,
                                            const SaddleRefinementOptions& options) {
  const PatternToPixel map = [&H_pixel_pattern](const Eigen::Vector2d& s) {
    return ApplyHomography(H_pixel_pattern, s);
  };
  return RefineSaddleIn(Smooth(image, options.smoothing_sigma_px), map, options);
}

SaddleRefinementStats RefineChessboardSaddles(const ImageU8& image, int cols, int rows,
                                              std::vector<Eigen::Vector2d>* corners,
                                              const SaddleRefinementOptions& options) {
  SaddleRefinementStats stats;
  if (cols < 2 || rows < 2 || corners->size() != std::size_t(cols * rows)) return stats;
  const Smoothed smoothed = Smooth(image, options.smoothing_sigma_px);
  for (int pass = 0; pass < options.passes; ++pass) {
    stats = {};
    std::vector<Eigen::Vector2d> next = *corners;
    for (int r = 0; r < rows; ++r) {
      for (int c = 0; c < cols; ++c) {
        const auto map = LocalMap(*corners, cols, rows, c, r);
        const auto refined = map ? RefineSaddleIn(smoothed, *map, options) : std::nullopt;
        if (refined) {
          next[std::size_t(r * cols + c)] = *refined;
          ++stats.refined;
        } else {
          ++stats.kept;
        }
      }
    }
    *corners = std::move(next);
  }
  return stats;
}

}  // namespace calbench
