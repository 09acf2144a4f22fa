#include "libcal/ultrasound/point_segmentation.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "libcal/camera/opencv_api.h"

namespace calbench {
namespace {

struct Window {
  int u0, v0, u1, v1;  // inclusive
  int width() const { return u1 - u0 + 1; }
  int height() const { return v1 - v0 + 1; }
  bool on_edge(int u, int v) const { return u == u0 || u == u1 || v == v0 || v == v1; }
};

Window CheckedWindow(const ImageU8& image, const PointSegmentationOptions& o) {
  const Window w{o.u_min, o.v_min, o.u_max < 0 ? image.width - 1 : o.u_max, o.v_max < 0 ? image.height - 1 : o.v_max};
  if (w.u0 < 0 || w.v0 < 0 || w.u1 >= image.width || w.v1 >= image.height || w.u0 > w.u1 || w.v0 > w.v1) {
    std::ostringstream m;
    m << "needle point segmentation: search window [" << w.u0 << ", " << w.u1 << "] x [" << w.v0 << ", " << w.v1
      << "] is empty or outside the " << image.width << " x " << image.height << " image";
    throw std::invalid_argument(m.str());
  }
  return w;
}

void CheckOptions(const ImageU8& image, const Eigen::Vector2d& spacing, const PointSegmentationOptions& o) {
  const auto require = [](bool ok, const char* what) {
    if (!ok) throw std::invalid_argument(std::string("needle point segmentation: ") + what);
  };
  require(!image.empty() && image.pixels.size() == std::size_t(image.width) * std::size_t(image.height),
          "the image is empty or its size does not match its pixels");
  require(spacing.allFinite() && spacing.minCoeff() > 0, "the pixel spacing must be positive and finite");
  require(o.smoothing_mm >= 0 && o.smoothing_mm <= 5, "smoothing_mm must be in [0, 5]");
  require(o.second_echo_distance_mm >= 0, "second_echo_distance_mm must be >= 0");
  require(o.min_contrast_grey > 0 && o.min_contrast_grey < 255, "min_contrast_grey must be in (0, 255)");
  require(o.blob_fraction > 0 && o.blob_fraction < 1, "blob_fraction must be in (0, 1)");
  require(o.second_echo_fraction > o.blob_fraction && o.second_echo_fraction <= 1,
          "second_echo_fraction must be in (blob_fraction, 1]");
  require(o.max_blob_mm2 > 0, "max_blob_mm2 must be > 0");
}

// The median grey level of the window (a histogram: bounded, exact).
double MedianGrey(const ImageU8& image, const Window& w) {
  std::array<std::size_t, 256> histogram{};
  for (int v = w.v0; v <= w.v1; ++v)
    for (int u = w.u0; u <= w.u1; ++u) ++histogram[image.at(u, v)];
  const std::size_t half = (std::size_t(w.width()) * std::size_t(w.height()) + 1) / 2;
  std::size_t seen = 0;
  for (int g = 0; g < 256; ++g) {
    seen += histogram[std::size_t(g)];
    if (seen >= half) return g;
  }
  return 255;
}

std::string Grey(double g) {
  std::ostringstream s;
  s.precision(3);
  s << g;
  return s.str();
}

}  // namespace

PointSegmentation SegmentNeedlePoint(const ImageU8& image, const Eigen::Vector2d& spacing,
                                     const PointSegmentationOptions& options) {
  CheckOptions(image, spacing, options);
  const Window w = CheckedWindow(image, options);
  const std::vector<float> smooth = GaussianSmoothedUnit(image, options.smoothing_mm / spacing.mean());
  const auto at = [&](int u, int v) { return 255.0 * smooth[std::size_t(v) * std::size_t(image.width) + std::size_t(u)]; };

  PointSegmentation r;
  r.background_grey = MedianGrey(image, w);
  int peak_u = w.u0, peak_v = w.v0;
  for (int v = w.v0; v <= w.v1; ++v)
    for (int u = w.u0; u <= w.u1; ++u)
      if (at(u, v) > at(peak_u, peak_v)) peak_u = u, peak_v = v;
  r.peak_grey = at(peak_u, peak_v);
  const double contrast = r.peak_grey - r.background_grey;
  if (contrast < options.min_contrast_grey) {
    r.reason = "no needle echo found: the brightest spot is " + Grey(contrast) +
               " grey levels above the background (" + Grey(r.background_grey) + "), under the " +
               Grey(options.min_contrast_grey) + " required";
    return r;
  }

  // The blob: 4-connected to the peak above the level (an explicit stack:
  // bounded by the window).
  const double level = r.background_grey + options.blob_fraction * contrast;
  std::vector<std::uint8_t> in_blob(std::size_t(w.width()) * std::size_t(w.height()), 0);
  const auto index = [&](int u, int v) { return std::size_t(v - w.v0) * std::size_t(w.width()) + std::size_t(u - w.u0); };
  std::vector<std::pair<int, int>> stack{{peak_u, peak_v}};
  in_blob[index(peak_u, peak_v)] = 1;
  bool touches_edge = false;
  double sum_w = 0;
  Eigen::Vector2d sum_p = Eigen::Vector2d::Zero();
  Eigen::Matrix2d sum_pp = Eigen::Matrix2d::Zero();
  while (!stack.empty()) {
    const auto [u, v] = stack.back();
    stack.pop_back();
    ++r.blob_pixels;
    touches_edge |= w.on_edge(u, v);
    const double weight = at(u, v) - level;
    const Eigen::Vector2d p(u, v);
    sum_w += weight;
    sum_p += weight * p;
    sum_pp += weight * p * p.transpose();
    for (const auto& [du, dv] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}}) {
      const int nu = u + du, nv = v + dv;
      if (nu < w.u0 || nu > w.u1 || nv < w.v0 || nv > w.v1 || in_blob[index(nu, nv)] || at(nu, nv) <= level) continue;
      in_blob[index(nu, nv)] = 1;
      stack.push_back({nu, nv});
    }
  }
  r.blob_area_mm2 = r.blob_pixels * spacing.x() * spacing.y();
  const Eigen::Vector2d centre = sum_p / sum_w;
  const Eigen::Matrix2d moments = sum_pp / sum_w - centre * centre.transpose();
  r.spread_mm2 = spacing.asDiagonal() * moments * spacing.asDiagonal();
  r.pixel = centre;
  r.image_mm = centre.cwiseProduct(spacing);

  std::ostringstream where;
  where.precision(4);
  where << "the echo at (" << centre.x() << ", " << centre.y() << ") px";
  if (r.blob_area_mm2 > options.max_blob_mm2) {
    r.reason = "no needle echo found: " + where.str() + " covers " + Grey(r.blob_area_mm2) +
               " mm^2, more than a needle's cross-section (max " + Grey(options.max_blob_mm2) +
               " mm^2): a wall, a face or a reverberation";
    return r;
  }
  if (touches_edge) {
    r.reason = "needle echo cut by the edge of the search window: " + where.str() +
               " would be biased; move the needle into the image";
    return r;
  }
  const double second = r.background_grey + options.second_echo_fraction * contrast;
  for (int v = w.v0; v <= w.v1; ++v)
    for (int u = w.u0; u <= w.u1; ++u)
      if (!in_blob[index(u, v)] && at(u, v) > second &&
          (Eigen::Vector2d(u, v) - centre).cwiseProduct(spacing).norm() > options.second_echo_distance_mm) {
        std::ostringstream m;
        m << "two needle-like echoes: " << where.str() << " and another at (" << u << ", " << v
          << ") px nearly as bright; narrow the search window or remove the other reflector";
        r.reason = m.str();
        return r;
      }
  r.found = true;
  return r;
}

}  // namespace calbench
