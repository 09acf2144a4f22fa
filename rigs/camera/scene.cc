#include "rigs/camera/scene.h"

#include "libcal/camera/detection.h"

#include <Eigen/Geometry>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <random>
#include <stdexcept>

extern "C" {
#include <apriltag/apriltag.h>
#include <apriltag/tag36h11.h>
}

namespace calbench {
namespace {

// tag36h11 as an 8x8 cell table per tag (border included), built once from
// libapriltag so the bit layout is libapriltag's own.
class Tag36h11Cells {
 public:
  static const Tag36h11Cells& Get() {
    static const Tag36h11Cells instance;
    return instance;
  }
  int num_tags() const { return int(codes_.size()); }
  // Cell (cx, ry): cx from the left, ry from the top of the upright tag.
  bool IsBlack(int id, int cx, int ry) const {
    if (cx <= 0 || cx >= 7 || ry <= 0 || ry >= 7) return true;  // black border
    const int bit = bit_index_[std::size_t(ry * 8 + cx)];
    return ((codes_[std::size_t(id)] >> (35 - bit)) & 1u) == 0;  // set bits are white
  }

 private:
  Tag36h11Cells() {
    std::unique_ptr<apriltag_family_t, void (*)(apriltag_family_t*)> f(tag36h11_create(),
                                                                        tag36h11_destroy);
    codes_.assign(f->codes, f->codes + f->ncodes);
    bit_index_.fill(0);
    for (std::uint32_t i = 0; i < f->nbits; ++i) {
      bit_index_[std::size_t(f->bit_y[i] * 8 + f->bit_x[i])] = int(i);
    }
  }
  std::vector<std::uint64_t> codes_;
  std::array<int, 64> bit_index_;
};

double GapMm(const AprilGridPattern& p) { return p.tag_spacing_ratio * p.tag_size_mm; }
double PitchMm(const AprilGridPattern& p) { return p.tag_size_mm + GapMm(p); }
double MarginMm(const AprilGridPattern& p) { return p.margin_mm < 0 ? GapMm(p) : p.margin_mm; }

}  // namespace

// The corner layouts are the detector's (libcal/camera/detection.h), so
// that rendered truth and detections can never disagree on corner ids.
std::vector<Eigen::Vector3d> CornerPoints(const ChessboardPattern& p) {
  return TargetPoints(ChessboardSpec{p.inner_cols, p.inner_rows, p.square_mm});
}

std::vector<Eigen::Vector3d> CornerPoints(const AprilGridPattern& p) {
  return TargetPoints(AprilGridSpec{p.tag_cols, p.tag_rows, p.tag_size_mm, p.tag_spacing_ratio,
                                    p.first_id});
}

std::vector<Eigen::Vector3d> CornerPoints(const TargetPattern& p) {
  return std::visit([](const auto& q) { return CornerPoints(q); }, p);
}

Rect2 Extent(const ChessboardPattern& p) {
  // Squares span [-1, inner_cols] x [-1, inner_rows] square units.
  const double e = p.square_mm + p.margin_mm;
  return {-e, -e, p.inner_cols * p.square_mm + p.margin_mm,
          p.inner_rows * p.square_mm + p.margin_mm};
}

Rect2 Extent(const AprilGridPattern& p) {
  const double m = MarginMm(p);
  return {-m, -m, p.tag_cols * PitchMm(p) - GapMm(p) + m, p.tag_rows * PitchMm(p) - GapMm(p) + m};
}

Rect2 Extent(const TargetPattern& p) {
  return std::visit([](const auto& q) { return Extent(q); }, p);
}

bool IsBlack(const ChessboardPattern& p, double x, double y) {
  const double inv = 1.0 / p.square_mm;
  const double u = x * inv, v = y * inv;
  // Squares span [-1, inner_cols] x [-1, inner_rows] in square units.
  if (u < -1 || v < -1 || u >= p.inner_cols || v >= p.inner_rows) return false;
  const long i = long(std::floor(u)), j = long(std::floor(v));
  return ((i + j) & 1) == 0;
}

bool IsBlack(const AprilGridPattern& p, double x, double y) {
  const double pitch = PitchMm(p), s = p.tag_size_mm;
  const double gx = std::floor(x / pitch), gy = std::floor(y / pitch);
  const double u = x - gx * pitch, v = y - gy * pitch;  // within the pitch cell
  const int tc = int(gx), tr = int(gy);
  if (tc < 0 || tr < 0 || tc >= p.tag_cols || tr >= p.tag_rows) return false;  // margin
  if (u < s && v < s) {
    const int id = p.first_id + tc + tr * p.tag_cols;
    const Tag36h11Cells& tags = Tag36h11Cells::Get();
    if (id < 0 || id >= tags.num_tags()) throw std::out_of_range("tag36h11 has 587 tags");
    const double cell = s / 8;
    const int cx = std::min(7, int(u / cell));
    const int ry = 7 - std::min(7, int(v / cell));  // y is up, tag rows count from the top
    return tags.IsBlack(id, cx, ry);
  }
  // In a gap: only the crossing squares (upper-right of this tag) are black.
  return p.corner_squares && u >= s && v >= s && tc + 1 < p.tag_cols && tr + 1 < p.tag_rows;
}

int Scene::AddTarget(const TargetPattern& pattern, const RigidTransform& T_camera_object) {
  targets.push_back({pattern, T_camera_object});
  return int(targets.size()) - 1;
}

int Scene::AddMirror(const Mirror& mirror) {
  mirrors.push_back(mirror);
  return int(mirrors.size()) - 1;
}

std::vector<double> Needle::EdgePositionsMm() const {
  std::vector<double> edges;
  for (int k = 0; k < num_bands; ++k) {
    const double start = first_band_mm + k * band_pitch_mm;
    for (double e : {start, start + band_width_mm}) {
      if (e > 0 && e < length_mm) edges.push_back(e);
    }
  }
  std::sort(edges.begin(), edges.end());
  return edges;
}

bool Needle::IsBlackAt(double axial_mm) const {
  const double u = axial_mm - first_band_mm;
  if (u < 0 || band_pitch_mm <= 0) return false;
  const double k = std::floor(u / band_pitch_mm);
  return k < num_bands && u - k * band_pitch_mm < band_width_mm;
}

Needle NeedleThrough(const Eigen::Vector3d& point_camera, double angle_to_axis, double azimuth,
                     double tip_to_point_mm) {
  Needle n;
  n.direction_camera = Eigen::Vector3d(std::sin(angle_to_axis) * std::cos(azimuth),
                                       std::sin(angle_to_axis) * std::sin(azimuth),
                                       std::cos(angle_to_axis));
  n.tip_camera = point_camera - tip_to_point_mm * n.direction_camera;
  // The lamp: where the view of point_camera, mirrored in the plane
  // normal to the needle, points (that is where a cylinder reflects the
  // camera's view), turned 25 degrees about the needle so that the
  // highlight runs beside the centreline.
  const Eigen::Vector3d& a = n.direction_camera;
  const Eigen::Vector3d view = -point_camera.normalized();
  const Eigen::Vector3d mirrored = view - 2 * view.dot(a) * a;
  n.light_direction_camera = Eigen::AngleAxisd(25 * M_PI / 180, a) * mirrored;
  return n;
}

bool ClutterShape::Contains(const Eigen::Vector2d& p) const {
  const Eigen::Vector2d d = p - centre;
  if (kind == Disc) return d.squaredNorm() <= half_size.x() * half_size.x();
  const double c = std::cos(angle), s = std::sin(angle);
  const double u = c * d.x() + s * d.y(), v = -s * d.x() + c * d.y();
  return std::abs(u) <= half_size.x() && std::abs(v) <= half_size.y();
}

double ClutterPlane::AlbedoAt(double x, double y) const {
  const Eigen::Vector2d p(x, y);
  for (auto it = shapes.rbegin(); it != shapes.rend(); ++it) {
    if (it->Contains(p)) return it->albedo;
  }
  double a = base_albedo;
  for (std::size_t k = 0; k < texture_frequency.size(); ++k) {
    a += texture_amplitude[k] * std::sin(texture_frequency[k].dot(p) + texture_phase[k]);
  }
  return std::clamp(a, 0.02, 0.98);
}

ClutterPlane RandomClutterPlane(const RigidTransform& T_camera_plane, const Rect2& rect,
                                int num_shapes, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> unit(0, 1);
  auto uniform = [&](double lo, double hi) { return lo + (hi - lo) * unit(rng); };
  ClutterPlane plane;
  plane.T_camera_plane = T_camera_plane;
  plane.rect = rect;
  plane.base_albedo = uniform(0.3, 0.6);
  const double size = std::max(rect.x_max - rect.x_min, rect.y_max - rect.y_min);
  for (int k = 0; k < 4; ++k) {
    const double period = uniform(0.05, 0.5) * size, dir = uniform(0, 2 * M_PI);
    plane.texture_frequency.emplace_back(2 * M_PI / period * std::cos(dir),
                                         2 * M_PI / period * std::sin(dir));
    plane.texture_amplitude.push_back(uniform(0.03, 0.1));
    plane.texture_phase.push_back(uniform(0, 2 * M_PI));
  }
  for (int i = 0; i < num_shapes; ++i) {
    ClutterShape s;
    s.kind = ClutterShape::Kind(i % 3);
    s.centre = {uniform(rect.x_min, rect.x_max), uniform(rect.y_min, rect.y_max)};
    s.angle = uniform(0, M_PI);
    s.albedo = uniform(0.04, 0.95);
    const double scale = uniform(0.03, 0.15) * size;
    if (s.kind == ClutterShape::Disc) s.half_size = {scale, scale};
    if (s.kind == ClutterShape::Box) s.half_size = {scale, uniform(0.3, 1.0) * scale};
    if (s.kind == ClutterShape::Stroke) s.half_size = {2 * scale, uniform(0.005, 0.02) * size};
    plane.shapes.push_back(s);
  }
  return plane;
}

int Scene::AddNeedle(const Needle& needle) {
  needles.push_back(needle);
  return int(needles.size()) - 1;
}

int Scene::AddClutter(const ClutterPlane& plane) {
  clutter.push_back(plane);
  return int(clutter.size()) - 1;
}

RigidTransform BoardOnMirror(const Mirror& mirror, const ChessboardPattern& board,
                             const Eigen::Vector2d& extent_origin, double board_thickness_mm) {
  // Board x along mirror x, board z into the glass: the camera sees the
  // print from the board's -z side, the mrcal/OpenCV view, so detectors
  // label the corners as for a free-standing board.
  const Rect2 e = Extent(board);
  const Eigen::Matrix3d R_mirror_board = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Vector3d t_mirror_board(extent_origin.x() - e.x_min, extent_origin.y() + e.y_max,
                                       board_thickness_mm);
  return mirror.T_camera_mirror * RigidTransform(R_mirror_board, t_mirror_board);
}

void ValidateScene(const Scene& scene) {
  for (std::size_t ni = 0; ni < scene.needles.size(); ++ni) {
    const Needle& n = scene.needles[ni];
    if (!(n.diameter_mm > 0) || !(n.length_mm > 0) ||
        std::abs(n.direction_camera.norm() - 1) > 1e-6) {
      throw std::invalid_argument("needle " + std::to_string(ni) +
                                  ": needs a positive diameter and length and a unit direction");
    }
  }
  for (std::size_t mi = 0; mi < scene.mirrors.size(); ++mi) {
    const Mirror& m = scene.mirrors[mi];
    const Rect2 glass = m.GlassRect(), refl = m.ReflectiveRect();
    if (refl.x_min < glass.x_min || refl.y_min < glass.y_min || refl.x_max > glass.x_max ||
        refl.y_max > glass.y_max) {
      throw std::invalid_argument("mirror " + std::to_string(mi) +
                                  ": reflective region extends past the glass");
    }
    const RigidTransform T_mirror_camera = m.T_camera_mirror.inverse();
    for (std::size_t ti = 0; ti < scene.targets.size(); ++ti) {
      const RigidTransform T_mirror_target = T_mirror_camera * scene.targets[ti].T_camera_object;
      const bool parallel = std::abs(T_mirror_target.rotation()(2, 2)) > 1 - 1e-9;
      const bool mounted = std::abs(T_mirror_target.translation().z()) < 20;
      if (!parallel || !mounted) continue;
      // The target's printed area as a mirror-frame bounding rectangle.
      const Rect2 e = Extent(scene.targets[ti].pattern);
      Rect2 box{1e300, 1e300, -1e300, -1e300};
      for (double x : {e.x_min, e.x_max}) {
        for (double y : {e.y_min, e.y_max}) {
          const Eigen::Vector3d q = T_mirror_target * Eigen::Vector3d(x, y, 0);
          box = {std::min(box.x_min, q.x()), std::min(box.y_min, q.y()),
                 std::max(box.x_max, q.x()), std::max(box.y_max, q.y())};
        }
      }
      if (box.Overlaps(refl)) {
        throw std::invalid_argument("target " + std::to_string(ti) + " mounted on mirror " +
                                    std::to_string(mi) + " overlaps its reflective region");
      }
    }
  }
}

namespace {

// Depth behind the front surface of the plain mirror that reflects a ray
// at incidence cos_theta exactly as the back-silvered slab does.
double EffectiveDepth(const Mirror& m, double cos_theta) {
  if (m.kind == Mirror::FirstSurface) return 0;
  const double sin2 = 1 - cos_theta * cos_theta;
  const double n = m.refractive_index;
  return m.glass_thickness_mm * cos_theta / std::sqrt(n * n - sin2);
}

}  // namespace

MirrorImage ImageInMirror(const Mirror& mirror, const Eigen::Vector3d& p_camera) {
  MirrorImage out;
  const RigidTransform T_mirror_camera = mirror.T_camera_mirror.inverse();
  const Eigen::Vector3d p = T_mirror_camera * p_camera;       // the point, mirror frame
  const Eigen::Vector3d c = T_mirror_camera.translation();    // the camera centre
  if (p.z() <= 0 || c.z() <= 0) return out;
  // Fixed point: theta from the ray to the current virtual point, which is
  // the reflection of p across z = -delta(theta). delta varies slowly with
  // theta, so this converges in a handful of steps.
  Eigen::Vector3d v(p.x(), p.y(), -p.z());
  for (int it = 0; it < 50; ++it) {
    const Eigen::Vector3d d = (v - c).normalized();
    const double delta = EffectiveDepth(mirror, std::abs(d.z()));
    const Eigen::Vector3d v_next(p.x(), p.y(), -p.z() - 2 * delta);
    const bool converged = (v_next - v).norm() < 1e-12;
    v = v_next;
    if (converged) break;
  }
  const Eigen::Vector3d d = v - c;
  const Eigen::Vector3d front = c + d * (-c.z() / d.z());
  // The viewing ray meets the effective plane z = -delta at on_silver; the
  // reflected ray climbs back to z = 0 symmetrically, so it leaves at
  // 2 * on_silver - front (laterally).
  const double delta = EffectiveDepth(mirror, std::abs(d.normalized().z()));
  const Eigen::Vector3d on_silver = c + d * ((-delta - c.z()) / d.z());
  const Eigen::Vector3d exit(2 * on_silver.x() - front.x(), 2 * on_silver.y() - front.y(), 0);
  out.virtual_point = mirror.T_camera_mirror * v;
  out.front_hit = mirror.T_camera_mirror * front;
  out.exit_point = mirror.T_camera_mirror * exit;
  out.valid = mirror.GlassRect().Contains(front.x(), front.y()) &&
              mirror.ReflectiveRect().Contains(front.x(), front.y());
  return out;
}

}  // namespace calbench
