#include "libcal/marker/shaft_segmentation.h"

#include <Eigen/Eigenvalues>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <numeric>
#include <random>

#include "libcal/geometry/ransac.h"

namespace calbench {
namespace {

// The parameter interval [s_in, s_out] of the line (unit direction)
// inside the box of voxel centres; false when it misses.
bool ClipLine(const Volume& volume, const Line3& line, double& s_in, double& s_out) {
  const std::optional<Eigen::Vector3d> entry = LineEntry(volume, line.point, line.direction);
  const std::optional<Eigen::Vector3d> exit = LineEntry(volume, line.point, -line.direction);
  if (!entry || !exit) return false;
  s_in = (*entry - line.point).dot(line.direction);
  s_out = (*exit - line.point).dot(line.direction);
  return s_in < s_out;
}

struct Cell {
  std::vector<int> points;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  Eigen::Vector3d direction = Eigen::Vector3d::UnitX();
  double eigen_ratio = 1;  // lambda_2 / lambda_1
};

// Collects the strided voxels above the threshold (inside the prediction's
// cylinder when given).
// region_voxels (with a prediction): counts every strided voxel of the region.
std::vector<Eigen::Vector3d> BrightPoints(const Volume& volume, const ShaftSegmentationOptions& options,
                                          const ShaftSearchRegion* prediction, std::size_t* region_voxels = nullptr) {
  Eigen::Vector3i lo = Eigen::Vector3i::Zero();
  Eigen::Vector3i hi(volume.size[0] - 1, volume.size[1] - 1, volume.size[2] - 1);
  if (prediction) {
    double a = 0, b = 0;
    if (!ClipLine(volume, prediction->axis, a, b)) return {};
    const Eigen::Vector3d p = prediction->axis.point + a * prediction->axis.direction;
    const Eigen::Vector3d q = prediction->axis.point + b * prediction->axis.direction;
    const Eigen::Vector3d r = Eigen::Vector3d::Constant(prediction->radius_mm);
    const Eigen::Vector3d gl = (p.cwiseMin(q) - r - volume.origin).cwiseQuotient(volume.spacing);
    const Eigen::Vector3d gh = (p.cwiseMax(q) + r - volume.origin).cwiseQuotient(volume.spacing);
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::clamp(int(std::floor(gl[k])), 0, volume.size[std::size_t(k)] - 1);
      hi[k] = std::clamp(int(std::ceil(gh[k])), 0, volume.size[std::size_t(k)] - 1);
    }
  }
  const int step = std::max(1, options.stride);
  const double r2 = prediction ? prediction->radius_mm * prediction->radius_mm : 0;
  const std::size_t nx = std::size_t(volume.size[0]), nxy = nx * std::size_t(volume.size[1]);
  std::vector<Eigen::Vector3d> points;
  for (int z = lo.z(); z <= hi.z(); z += step) {
    for (int y = lo.y(); y <= hi.y(); y += step) {
      const float* row = volume.data.data() + std::size_t(z) * nxy + std::size_t(y) * nx;
      for (int x = lo.x(); x <= hi.x(); x += step) {
        if (region_voxels) {
          // Every voxel of the region counts (the band's fill fraction).
          const Eigen::Vector3d p = volume.origin + volume.spacing.cwiseProduct(Eigen::Vector3d(x, y, z));
          if ((p - prediction->axis.point).cross(prediction->axis.direction).squaredNorm() > r2) continue;
          ++*region_voxels;
          if (row[x] > options.threshold) points.push_back(p);
          continue;
        }
        if (!(row[x] > options.threshold)) continue;
        const Eigen::Vector3d p = volume.origin + volume.spacing.cwiseProduct(Eigen::Vector3d(x, y, z));
        if (prediction) {
          const Eigen::Vector3d w = p - prediction->axis.point;
          if (w.cross(prediction->axis.direction).squaredNorm() > r2) continue;
        }
        points.push_back(p);
      }
    }
  }
  return points;
}

// A seeded random subsample of at most max_points (partial Fisher-Yates).
void Subsample(std::vector<Eigen::Vector3d>& points, int max_points, std::uint64_t seed) {
  const std::size_t keep = std::size_t(std::max(1, max_points));
  if (points.size() <= keep) return;
  std::mt19937_64 rng(seed);
  for (std::size_t k = 0; k < keep; ++k) {
    std::uniform_int_distribution<std::size_t> pick(k, points.size() - 1);
    std::swap(points[k], points[pick(rng)]);
  }
  points.resize(keep);
}

// Bins the points into cubic cells and runs PCA on each populated cell.
void CellScatter(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector3d& origin,
                 const ShaftSegmentationOptions& options, std::vector<Cell>& cells) {
  std::vector<std::pair<std::int64_t, int>> keyed(points.size());
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Eigen::Vector3d g = (points[i] - origin) / options.cell_size_mm;
    const std::int64_t a = std::int64_t(std::floor(g.x())), b = std::int64_t(std::floor(g.y())),
                       c = std::int64_t(std::floor(g.z()));
    keyed[i] = {(a * 4096 + b) * 4096 + c, int(i)};
  }
  std::sort(keyed.begin(), keyed.end());
  for (std::size_t i = 0; i < keyed.size();) {
    std::size_t j = i;
    while (j < keyed.size() && keyed[j].first == keyed[i].first) ++j;
    if (int(j - i) >= options.min_cell_points) {
      Cell cell;
      for (std::size_t k = i; k < j; ++k) cell.points.push_back(keyed[k].second);
      for (int p : cell.points) cell.centroid += points[std::size_t(p)];
      cell.centroid /= double(cell.points.size());
      Eigen::Matrix3d S = Eigen::Matrix3d::Zero();
      for (int p : cell.points) {
        const Eigen::Vector3d d = points[std::size_t(p)] - cell.centroid;
        S += d * d.transpose();
      }
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(S);
      const double l1 = eig.eigenvalues()(2), l2 = eig.eigenvalues()(1);
      cell.direction = eig.eigenvectors().col(2);
      cell.eigen_ratio = l1 > 0 ? l2 / l1 : 1;
      cells.push_back(std::move(cell));
    }
    i = j;
  }
}

int FindRoot(std::vector<int>& parent, int i) {
  while (parent[std::size_t(i)] != i) i = parent[std::size_t(i)] = parent[std::size_t(parent[std::size_t(i)])];
  return i;
}

// Adjoining eccentric cells of similar alignment, grouped; returns the
// cells of the chosen group (most points, aligned with the prediction).
std::vector<int> ShaftGroup(const std::vector<Cell>& cells, const std::vector<int>& eccentric,
                            const ShaftSegmentationOptions& options, const ShaftSearchRegion* prediction) {
  const double cos_align = std::cos(options.max_alignment_deg * std::numbers::pi / 180);
  // Adjoining: centroids within 2.5 cells, so that a cell the shaft only
  // clips at a corner (not eccentric) does not cut the chain.
  const double reach = 2.5 * options.cell_size_mm;
  std::vector<int> parent(eccentric.size());
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t i = 0; i < eccentric.size(); ++i) {
    const Cell& a = cells[std::size_t(eccentric[i])];
    for (std::size_t j = i + 1; j < eccentric.size(); ++j) {
      const Cell& b = cells[std::size_t(eccentric[j])];
      const Eigen::Vector3d d = b.centroid - a.centroid;
      if (d.norm() > reach) continue;
      if (std::abs(a.direction.dot(b.direction)) < cos_align) continue;
      if (d.cross(a.direction).norm() > options.max_offset_mm ||
          d.cross(b.direction).norm() > options.max_offset_mm)
        continue;
      parent[std::size_t(FindRoot(parent, int(i)))] = FindRoot(parent, int(j));
    }
  }
  std::vector<double> score(eccentric.size(), 0);
  for (std::size_t i = 0; i < eccentric.size(); ++i) {
    const Cell& c = cells[std::size_t(eccentric[i])];
    const bool aligned = !prediction || std::abs(c.direction.dot(prediction->axis.direction)) >= cos_align;
    if (aligned) score[std::size_t(FindRoot(parent, int(i)))] += double(c.points.size());
  }
  const auto best = std::max_element(score.begin(), score.end());
  std::vector<int> group;
  if (best == score.end() || *best <= 0) return group;
  const int root = int(best - score.begin());
  for (std::size_t i = 0; i < eccentric.size(); ++i) {
    if (FindRoot(parent, int(i)) == root) group.push_back(eccentric[i]);
  }
  return group;
}

// The axis from the band's points whose mirror image across the axis
// (along u: perpendicular to the axis and to the apex, across the shaft as
// the probe sees it) lies in the imaged region too: inside the box and
// with data there (a voxel outside the scanner's field of view is 0; in
// the strip's surroundings the echo's tails and the noise are not), PCA
// of them, repeated on the moved axis. The shaft's echo is symmetric
// across the shaft (a cylinder seen from the apex; the PSF blur is
// point-symmetric), but a boundary of the data that cuts the bright strip
// obliquely (the box, the field of view) leaves it sheared, and PCA turns
// the axis toward the longer side (the robot-chain bench's 24 x 19 x 30 mm
// box: 46 +- 29 mrad about y_A, -0.15 +- 0.22 mm across at the marker);
// keeping only mirrored pairs' support makes the region the points come
// from symmetric about the axis whatever cuts it. nullopt: too few points
// left.
std::optional<Line3> MirroredSupportAxis(const Volume& volume, const Line3& start,
                                         const ShaftSegmentationOptions& options,
                                         std::vector<Eigen::Vector3d>& kept) {
  Line3 line = start;
  ShaftSegmentationOptions dense = options;
  dense.stride = options.final_stride;
  for (int pass = 0; pass < options.mirror_passes; ++pass) {
    // The band about the current line: its cut is symmetric about it too.
    line.direction.normalize();
    const ShaftSearchRegion band{line, options.ransac_max_error_mm};
    const std::vector<Eigen::Vector3d> points = BrightPoints(volume, dense, &band);
    const Eigen::Vector3d d = line.direction.normalized();
    const Eigen::Vector3d across = d.cross(options.apex - line.point);
    if (!(across.norm() > 0)) return std::nullopt;
    const Eigen::Vector3d u = across.normalized();
    kept.clear();
    for (const Eigen::Vector3d& p : points) {
      const Eigen::Vector3d mirror = p - 2 * (p - line.point).dot(u) * u;
      if (volume.Contains(mirror) && volume.Sample(mirror) > 0) kept.push_back(p);
    }
    if (int(kept.size()) < options.min_shaft_points) return std::nullopt;
    const std::optional<Line3> refit = FitLine(kept);
    if (!refit) return std::nullopt;
    line = *refit;
    if (line.direction.dot(d) < 0) line.direction = -line.direction;
  }
  return line;
}

}  // namespace

std::optional<ShaftFrame> ShaftFrameFromAxis(const Volume& volume, const Line3& axis_toward_tip,
                                             const Eigen::Vector3d& apex) {
  Line3 line = axis_toward_tip;
  if (!(line.direction.norm() > 0)) return std::nullopt;
  line.direction.normalize();
  double s_in = 0, s_out = 0;
  if (!ClipLine(volume, line, s_in, s_out)) return std::nullopt;
  const std::optional<RigidTransform> T_im_A = ShaftFrameA(volume, apex, line.point, line.direction);
  if (!T_im_A) return std::nullopt;
  return ShaftFrame{*T_im_A, s_out - s_in};
}

const char* ShaftStatusName(ShaftStatus status) {
  switch (status) {
    case ShaftStatus::kOk: return "ok";
    case ShaftStatus::kInvalidVolume: return "invalid volume";
    case ShaftStatus::kTooFewBrightVoxels: return "too few bright voxels";
    case ShaftStatus::kNoShaft: return "no shaft in view";
    case ShaftStatus::kAxisOutsideVolume: return "axis outside the volume";
  }
  return "?";
}

ShaftSegmentation SegmentShaft(const Volume& volume, const ShaftSegmentationOptions& options,
                               const ShaftSearchRegion* prediction) {
  ShaftSegmentation result;
  try {
    CheckVolume(volume, "SegmentShaft");
  } catch (const VolumeError& e) {
    result.status = ShaftStatus::kInvalidVolume;
    result.reason = e.what();
    return result;
  }

  // 1. Threshold and random subsample.
  ShaftSearchRegion region;
  if (prediction) {
    region = *prediction;
    if (!(region.axis.direction.norm() > 0) || !region.axis.point.allFinite() || !(region.radius_mm > 0)) {
      result.status = ShaftStatus::kTooFewBrightVoxels;
      result.reason = "the predicted search region is degenerate (zero direction, non-finite point or radius <= 0)";
      return result;
    }
    region.axis.direction.normalize();
    prediction = &region;
  }
  std::vector<Eigen::Vector3d> points = BrightPoints(volume, options, prediction);
  result.bright_points = int(points.size());
  if (result.bright_points < options.min_bright_points) {
    result.status = ShaftStatus::kTooFewBrightVoxels;
    result.reason = fmt::format("{} voxels above grey level {} (every {}th voxel{}), fewer than {}",
                                result.bright_points, options.threshold, std::max(1, options.stride),
                                prediction ? ", in the predicted region" : "", options.min_bright_points);
    return result;
  }
  Subsample(points, options.max_points, options.seed);
  result.sampled_points = int(points.size());

  // 2. PCA per cell; 3. the group of adjoining, aligned, eccentric cells.
  // Two grids, the second offset by half a cell: a shaft that one grid cuts
  // into short pieces at a cell corner runs through the middle of the
  // other's cells.
  std::vector<Cell> cells;
  CellScatter(points, volume.origin, options, cells);
  CellScatter(points, volume.origin - Eigen::Vector3d::Constant(0.5 * options.cell_size_mm), options, cells);
  std::vector<int> eccentric;
  for (std::size_t i = 0; i < cells.size(); ++i) {
    if (cells[i].eigen_ratio < options.max_eigen_ratio) eccentric.push_back(int(i));
  }
  result.eccentric_cells = int(eccentric.size());
  const std::vector<int> group = ShaftGroup(cells, eccentric, options, prediction);
  result.shaft_cells = int(group.size());
  std::vector<char> in_group(points.size(), 0);
  for (int c : group) {
    for (int p : cells[std::size_t(c)].points) in_group[std::size_t(p)] = 1;
  }
  std::vector<Eigen::Vector3d> shaft_points;
  for (std::size_t p = 0; p < points.size(); ++p) {
    if (in_group[p]) shaft_points.push_back(points[p]);
  }
  if (int(shaft_points.size()) < options.min_shaft_points) {
    result.status = ShaftStatus::kNoShaft;
    result.reason = fmt::format(
        "{} bright points in {} cells, {} of them elongated (lambda2/lambda1 < {}); the largest aligned "
        "group has {} points, fewer than {}",
        result.sampled_points, cells.size(), eccentric.size(), options.max_eigen_ratio, shaft_points.size(),
        options.min_shaft_points);
    return result;
  }

  // 4. RANSAC drops the outliers; PCA of every sampled point in the band is
  // the axis (cells at the tip or clipped at a corner are not eccentric
  // but hold shaft points).
  RansacOptions ransac;
  ransac.max_error = options.ransac_max_error_mm;
  ransac.max_num_trials = 200;
  ransac.seed = options.seed;
  const RansacReport<LineEstimator> report = FitLineRansac(shaft_points, ransac);
  if (!report.success) {
    result.status = ShaftStatus::kNoShaft;
    result.reason = fmt::format("RANSAC found no line through {} points of the shaft cells", shaft_points.size());
    return result;
  }
  // The band about the PCA line, twice: RANSAC's line is one of many
  // through the shaft's cross-section, the PCA line its centre.
  std::vector<Eigen::Vector3d> inliers;
  std::optional<Line3> fitted = report.model;
  for (int pass = 0; pass < 2 && fitted; ++pass) {
    inliers.clear();
    for (const Eigen::Vector3d& p : points) {
      if (fitted->Distance(p) <= options.ransac_max_error_mm) inliers.push_back(p);
    }
    fitted = FitLine(inliers);
  }
  if (fitted && options.final_stride != options.stride) {
    // The final PCA on the band's voxels at the finer stride: the axis's
    // noise is the speckle's on the bright strip, which more voxels average.
    ShaftSegmentationOptions dense = options;
    dense.stride = options.final_stride;
    const ShaftSearchRegion band{*fitted, options.ransac_max_error_mm};
    std::size_t band_voxels = 0;
    std::vector<Eigen::Vector3d> band_points = BrightPoints(volume, dense, &band, &band_voxels);
    // A shaft is a bright strip on its top within the band; a band filled
    // with bright voxels is a bright region (a low threshold, a wall).
    const double fill = band_voxels ? double(band_points.size()) / double(band_voxels) : 0;
    if (fill > options.max_band_fill) {
      result.status = ShaftStatus::kNoShaft;
      result.reason = fmt::format("{:.0f} % of the voxels within {} mm of the best line are bright (at most {:.0f} % "
                                  "for a shaft): a bright region, not a shaft; raise the threshold ({})",
                                  100 * fill, options.ransac_max_error_mm, 100 * options.max_band_fill,
                                  options.threshold);
      return result;
    }
    const std::optional<Line3> refit = FitLine(band_points);
    if (refit && band_points.size() >= inliers.size()) {
      fitted = refit;
      inliers = std::move(band_points);
    }
  }
  if (!fitted || int(inliers.size()) < options.min_shaft_points) {
    result.status = ShaftStatus::kNoShaft;
    result.reason = fmt::format("{} points within {} mm of the RANSAC line, fewer than {}", inliers.size(),
                                options.ransac_max_error_mm, options.min_shaft_points);
    return result;
  }
  Line3 axis = *fitted;
  if (options.mirror_passes > 0) {
    std::vector<Eigen::Vector3d> kept;
    if (const std::optional<Line3> mirrored = MirroredSupportAxis(volume, axis, options, kept)) {
      axis = *mirrored;
      inliers = std::move(kept);
    }
  }

  // 5. Orientation and frame A.
  double s_in = 0, s_out = 0;
  if (!ClipLine(volume, axis, s_in, s_out)) {
    result.status = ShaftStatus::kAxisOutsideVolume;
    result.reason = "the fitted shaft axis does not cross the volume";
    return result;
  }
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Eigen::Vector3d& p : inliers) {
    const double s = (p - axis.point).dot(axis.direction);
    lo = std::min(lo, s);
    hi = std::max(hi, s);
  }
  const double gap_minus = lo - s_in, gap_plus = s_out - hi;  // >= 0 up to the band
  bool flip = false;
  if (prediction) {
    flip = axis.direction.dot(prediction->axis.direction) < 0;
    result.oriented_by = AxisOrientation::kPrediction;
  } else if (options.tip_direction) {
    flip = axis.direction.dot(*options.tip_direction) < 0;
    result.oriented_by = AxisOrientation::kTipDirection;
  } else if (std::abs(gap_plus - gap_minus) > options.cell_size_mm) {
    flip = gap_minus > gap_plus;  // the tip is the end far from the boundary
    result.oriented_by = AxisOrientation::kExtent;
  } else {
    flip = axis.direction.x() < 0;
    result.oriented_by = AxisOrientation::kConvention;
  }
  if (flip) axis.direction = -axis.direction;
  const std::optional<ShaftFrame> frame = ShaftFrameFromAxis(volume, axis, options.apex);
  if (!frame) {
    result.status = ShaftStatus::kAxisOutsideVolume;
    result.reason = "the shaft axis passes through the apex: frame A's y axis is undefined";
    return result;
  }
  result.frame = *frame;
  result.axis = axis;
  result.support_begin = std::numeric_limits<double>::infinity();
  result.support_end = -result.support_begin;
  double sum2 = 0;
  for (const Eigen::Vector3d& p : inliers) {
    const double s = (p - frame->origin()).dot(frame->z_axis());
    result.support_begin = std::min(result.support_begin, s);
    result.support_end = std::max(result.support_end, s);
    sum2 += axis.Distance(p) * axis.Distance(p);
  }
  result.rms_mm = std::sqrt(sum2 / double(inliers.size()));
  result.inliers = int(inliers.size());
  result.inlier_points = std::move(inliers);
  result.status = ShaftStatus::kOk;
  return result;
}

}  // namespace calbench
