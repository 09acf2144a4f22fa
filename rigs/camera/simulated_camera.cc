#include "rigs/camera/simulated_camera.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <mutex>
#include <random>
#include <stdexcept>

namespace calbench {

// The scene compiled for tracing: every object as a rectangle on the z = 0
// plane of a frame, with the camera-to-object rotation and the camera
// centre in that frame precomputed (primary rays all start at the origin).
struct SimulatedCamera::Tracer {
  enum Type { kChessboard, kAprilGrid, kMirror, kClutter, kNeedle };
  struct Surface {
    Eigen::Matrix3d R_object_camera;
    Eigen::Vector3d t_object_camera;  // the camera centre in the object frame
    Eigen::Vector3d normal_camera;    // object z axis, camera frame
    Rect2 rect;  // kNeedle: x_max = radius, y_max = length
    Type type;
    int index;  // into scene.targets, mirrors, clutter or needles
  };
  struct Hit {
    int surface = -1;
    double s = std::numeric_limits<double>::infinity();
    double x = 0, y = 0;   // object-frame hit point
    double dz = 0;         // object-frame ray direction z (sign: which face)
    double z = 0;          // kNeedle: axial position of the hit
  };

  const Scene& scene;
  const RenderOptions& options;
  std::vector<Surface> surfaces;

  Tracer(const Scene& sc, const RenderOptions& opt) : scene(sc), options(opt) {
    for (std::size_t i = 0; i < scene.targets.size(); ++i) {
      const SceneTarget& t = scene.targets[i];
      const Type type = std::holds_alternative<ChessboardPattern>(t.pattern) ? kChessboard
                                                                            : kAprilGrid;
      Add(t.T_camera_object, Extent(t.pattern), type, int(i));
    }
    for (std::size_t i = 0; i < scene.mirrors.size(); ++i) {
      Add(scene.mirrors[i].T_camera_mirror, scene.mirrors[i].GlassRect(), kMirror, int(i));
    }
    for (std::size_t i = 0; i < scene.clutter.size(); ++i) {
      Add(scene.clutter[i].T_camera_plane, scene.clutter[i].rect, kClutter, int(i));
    }
    for (std::size_t i = 0; i < scene.needles.size(); ++i) {
      const Needle& n = scene.needles[i];
      Add(NeedleFrame(n), {0, 0, n.radius_mm(), n.length_mm}, kNeedle, int(i));
    }
  }

  // Needle frame: origin at the tip, z along the axis.
  static RigidTransform NeedleFrame(const Needle& n) {
    const Eigen::Vector3d z = n.direction_camera.normalized();
    const Eigen::Vector3d x = z.unitOrthogonal();
    Eigen::Matrix3d R;
    R << x, z.cross(x), z;
    return {R, n.tip_camera};
  }

  // Smallest s in (1e-9, max_s) where o + s d meets the open cylinder
  // x^2 + y^2 = r^2, 0 <= z <= length (outer or, through the open end,
  // inner wall).
  static bool HitCylinder(const Eigen::Vector3d& o, const Eigen::Vector3d& d, double r,
                          double length, double max_s, Hit* hit) {
    const double a = d.x() * d.x() + d.y() * d.y();
    if (a == 0) return false;
    const double b = o.x() * d.x() + o.y() * d.y();
    const double c = o.x() * o.x() + o.y() * o.y() - r * r;
    const double disc = b * b - a * c;
    if (disc < 0) return false;
    const double root = std::sqrt(disc);
    for (double s : {(-b - root) / a, (-b + root) / a}) {
      if (!(s > 1e-9) || s >= max_s) continue;
      const double z = o.z() + s * d.z();
      if (z < 0 || z > length) continue;
      hit->s = s;
      hit->x = o.x() + s * d.x();
      hit->y = o.y() + s * d.y();
      hit->z = z;
      return true;
    }
    return false;
  }

  void Add(const RigidTransform& T_camera_object, const Rect2& rect, Type type, int index) {
    const RigidTransform T_object_camera = T_camera_object.inverse();
    surfaces.push_back({T_object_camera.rotation(), T_object_camera.translation(),
                        T_camera_object.rotation().col(2), rect, type, index});
  }

  // Nearest surface hit by origin + s * dir, s in (0, max_s), skipping one
  // surface (the one the ray leaves). Bounding-rectangle test per object.
  Hit Nearest(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, int skip = -1,
              double max_s = std::numeric_limits<double>::infinity(),
              bool from_camera = false) const {
    Hit best;
    best.s = max_s;
    for (std::size_t k = 0; k < surfaces.size(); ++k) {
      if (int(k) == skip) continue;
      const Surface& f = surfaces[k];
      const Eigen::Vector3d o =
          from_camera ? f.t_object_camera : Eigen::Vector3d(f.R_object_camera * origin + f.t_object_camera);
      const Eigen::Vector3d d = f.R_object_camera * dir;
      if (f.type == kNeedle) {
        Hit h;
        if (HitCylinder(o, d, f.rect.x_max, f.rect.y_max, best.s, &h)) {
          h.surface = int(k);
          best = h;
        }
        continue;
      }
      if (d.z() == 0) continue;
      const double s = -o.z() / d.z();
      if (!(s > 1e-9) || s >= best.s) continue;
      const double x = o.x() + s * d.x(), y = o.y() + s * d.y();
      if (!f.rect.Contains(x, y)) continue;
      best = {int(k), s, x, y, d.z()};
    }
    return best;
  }

  double TargetAlbedo(const Surface& f, double x, double y) const {
    const TargetPattern& p = scene.targets[std::size_t(f.index)].pattern;
    const bool black = f.type == kChessboard ? IsBlack(std::get<ChessboardPattern>(p), x, y)
                                             : IsBlack(std::get<AprilGridPattern>(p), x, y);
    return black ? options.black_albedo : options.white_albedo;
  }

  // Lambert + Phong on the needle's wall (normal turned to face the ray).
  double NeedleRadiance(const Surface& f, const Hit& h, const Eigen::Vector3d& dir) const {
    const Needle& n = scene.needles[std::size_t(f.index)];
    const Eigen::Vector3d view = -dir.normalized();
    Eigen::Vector3d normal = f.R_object_camera.transpose() * Eigen::Vector3d(h.x, h.y, 0).normalized();
    if (normal.dot(view) < 0) normal = -normal;
    const Eigen::Vector3d& light = n.light_direction_camera;
    const double lambert = std::max(0.0, normal.dot(light));
    const bool black = n.IsBlackAt(h.z);
    const double albedo = black ? n.band_albedo : n.metal_albedo;
    double value = albedo * (n.ambient + (1 - n.ambient) * lambert);
    if (!black && lambert > 0) {
      const Eigen::Vector3d reflected = 2 * normal.dot(light) * normal - light;
      value += n.specular * std::pow(std::max(0.0, reflected.dot(view)), n.shininess);
    }
    return value;
  }

  // Albedo (radiance over illumination) seen along a ray.
  double Radiance(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, int skip,
                  int bounces, bool from_camera) const {
    const Hit h = Nearest(origin, dir, skip, std::numeric_limits<double>::infinity(), from_camera);
    if (h.surface < 0) return scene.background_albedo;
    const Surface& f = surfaces[std::size_t(h.surface)];
    if (f.type == kClutter) return scene.clutter[std::size_t(f.index)].AlbedoAt(h.x, h.y);
    if (f.type == kNeedle) return NeedleRadiance(f, h, dir);
    if (f.type != kMirror) return TargetAlbedo(f, h.x, h.y);
    const Mirror& m = scene.mirrors[std::size_t(f.index)];
    // Only the front (+z) face of the reflective region reflects.
    if (h.dz >= 0 || !m.ReflectiveRect().Contains(h.x, h.y) || bounces >= options.max_bounces) {
      return m.surround_albedo;
    }
    const Eigen::Vector3d hit = origin + h.s * dir;
    const Eigen::Vector3d& n = f.normal_camera;
    const Eigen::Vector3d reflected = dir - 2 * dir.dot(n) * n;
    if (m.kind == Mirror::FirstSurface) {
      return Radiance(hit, reflected, h.surface, bounces + 1, false);
    }
    // Back-silvered: refract in, reflect at z = -t, refract out. The ray
    // leaves parallel to the plain reflection, shifted laterally by
    // 2 t tan(theta') = 2 t d_xy / sqrt(n^2 - sin^2 theta) (d unit).
    const Eigen::Vector3d d_local = f.R_object_camera * dir.normalized();
    const double sin2 = d_local.x() * d_local.x() + d_local.y() * d_local.y();
    const double ng = m.refractive_index;
    const double k = 2 * m.glass_thickness_mm / std::sqrt(ng * ng - sin2);
    const Eigen::Vector3d shift_local(k * d_local.x(), k * d_local.y(), 0);
    const Eigen::Vector3d exit = hit + f.R_object_camera.transpose() * shift_local;
    double value = Radiance(exit, reflected, h.surface, bounces + 1, false);
    if (m.front_reflectance > 0) {
      const double ghost = Radiance(hit, reflected, h.surface, bounces + 1, false);
      value = (1 - m.front_reflectance) * value + m.front_reflectance * ghost;
    }
    return value;
  }
};

SimulatedCamera::SimulatedCamera(std::string id, LensModel model, RenderOptions options)
    : id_(std::move(id)), model_(std::move(model)), options_(options) {
  if (options_.samples_per_axis < 1) throw std::invalid_argument("samples_per_axis must be >= 1");
}

void SimulatedCamera::SetOptions(const RenderOptions& options) {
  if (options.samples_per_axis < 1) throw std::invalid_argument("samples_per_axis must be >= 1");
  const bool new_lattice = options.ray_lattice_step_px != options_.ray_lattice_step_px;
  options_ = options;
  if (new_lattice) lattice_.reset();
  if (lattice_) ComputeVignetting();
  cached_irradiance_ = {};
}

void SimulatedCamera::SetScene(Scene scene) {
  ValidateScene(scene);
  scene_ = std::move(scene);
  cached_irradiance_ = {};
}

namespace {

// Lattice cell and bilinear weight of a pixel coordinate u.
struct LatticeCoord {
  int cell;
  float w;
};

LatticeCoord ToLattice(double u, double step, int lattice_n) {
  const double f = (u + 0.5) / step;
  const int cell = std::clamp(int(std::floor(f)), 0, lattice_n - 2);
  return {cell, float(f - cell)};
}

}  // namespace

// Unit rays at lattice positions -1/2 + k * step (pixel units), w x h,
// covering the imager.
struct SimulatedCamera::RayLattice {
  int w = 0, h = 0;
  double step = 1;
  std::vector<Eigen::Vector3f> rays;

  const Eigen::Vector3f& at(int a, int b) const {
    return rays[std::size_t(b) * std::size_t(w) + std::size_t(a)];
  }
  // Bilinear in the lattice; not unit length (plane hits need no unit rays).
  Eigen::Vector3f Interpolate(const LatticeCoord& cx, const LatticeCoord& cy) const {
    const Eigen::Vector3f* r0 = &rays[std::size_t(cy.cell) * std::size_t(w) + std::size_t(cx.cell)];
    const Eigen::Vector3f* r1 = r0 + w;
    return (1 - cy.w) * ((1 - cx.w) * r0[0] + cx.w * r0[1]) +
           cy.w * ((1 - cx.w) * r1[0] + cx.w * r1[1]);
  }
};

namespace {

std::string LatticeKey(const LensModel& model, double step) {
  std::string key = model.name();
  char buf[32];
  for (double v : model.intrinsics()) {
    std::snprintf(buf, sizeof buf, "|%.17g", v);
    key += buf;
  }
  std::snprintf(buf, sizeof buf, "|%dx%d|%.17g", model.imager().width, model.imager().height, step);
  return key + buf;
}

}  // namespace

void SimulatedCamera::PrepareRays() const {
  if (lattice_) return;
  const double step = options_.ray_lattice_step_px;
  if (!(step > 0)) throw std::invalid_argument("ray_lattice_step_px must be > 0");
  // Process-wide share: tests and benches build many twins of one camera.
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<const RayLattice>> shared;
  const std::string key = LatticeKey(model_, step);
  {
    const std::lock_guard<std::mutex> lock(mutex);
    if (auto found = shared[key].lock()) {
      lattice_ = found;
      ComputeVignetting();
      return;
    }
  }
  auto lattice = std::make_shared<RayLattice>();
  const ImagerSize im = model_.imager();
  lattice->step = step;
  lattice->w = int(std::ceil(im.width / step)) + 1;  // reaches past the far pixel edges
  lattice->h = int(std::ceil(im.height / step)) + 1;
  std::vector<Eigen::Vector2d> q;
  q.reserve(std::size_t(lattice->w) * std::size_t(lattice->h));
  for (int b = 0; b < lattice->h; ++b)
    for (int a = 0; a < lattice->w; ++a) q.emplace_back(-0.5 + a * step, -0.5 + b * step);
  const std::vector<Eigen::Vector3d> rays = model_.Unproject(q);
  lattice->rays.resize(rays.size());
  for (std::size_t i = 0; i < rays.size(); ++i) lattice->rays[i] = rays[i].cast<float>();
  {
    const std::lock_guard<std::mutex> lock(mutex);
    shared[key] = lattice;
  }
  lattice_ = std::move(lattice);
  ComputeVignetting();
}

void SimulatedCamera::ComputeVignetting() const {
  const ImagerSize im = model_.imager();
  const RayLattice& L = *lattice_;
  vignetting_.assign(std::size_t(im.width) * std::size_t(im.height), 1.0f);
  const double half_diag = 0.5 * std::hypot(im.width, im.height);
  for (int j = 0; j < im.height; ++j) {
    const LatticeCoord cy = ToLattice(j, L.step, L.h);
    for (int i = 0; i < im.width; ++i) {
      const Eigen::Vector3f d = L.Interpolate(ToLattice(i, L.step, L.w), cy).normalized();
      const double r2 = (std::pow(i - model_.cx(), 2) + std::pow(j - model_.cy(), 2)) /
                        (half_diag * half_diag);
      const double cos_theta = std::max(0.0f, d.z());
      const double gain = std::pow(cos_theta, options_.vignetting_cos_power) *
                          (1 + options_.vignetting_a * r2 + options_.vignetting_b * r2 * r2);
      vignetting_[std::size_t(j) * std::size_t(im.width) + std::size_t(i)] =
          float(std::max(0.0, gain));
    }
  }
}

namespace {

// Separable Gaussian blur, edges clamped.
void GaussianBlur(double sigma, ImageF32* img) {
  if (!(sigma > 0)) return;
  const int r = std::max(1, int(std::ceil(3 * sigma)));
  std::vector<float> k(std::size_t(2 * r + 1));
  double sum = 0;
  for (int i = -r; i <= r; ++i) sum += k[std::size_t(i + r)] = float(std::exp(-0.5 * i * i / (sigma * sigma)));
  for (float& v : k) v = float(v / sum);
  const int w = img->width, h = img->height;
  std::vector<float> line;
  for (int y = 0; y < h; ++y) {  // rows
    float* row = &img->pixels[std::size_t(y) * std::size_t(w)];
    line.assign(row, row + w);
    for (int x = 0; x < w; ++x) {
      float acc = 0;
      for (int i = -r; i <= r; ++i) acc += k[std::size_t(i + r)] * line[std::size_t(std::clamp(x + i, 0, w - 1))];
      row[x] = acc;
    }
  }
  std::vector<float> tmp(img->pixels);  // columns, cache-friendly row sweeps
  for (int y = 0; y < h; ++y) {
    float* out = &img->pixels[std::size_t(y) * std::size_t(w)];
    std::fill(out, out + w, 0.0f);
    for (int i = -r; i <= r; ++i) {
      const float* in = &tmp[std::size_t(std::clamp(y + i, 0, h - 1)) * std::size_t(w)];
      const float kk = k[std::size_t(i + r)];
      for (int x = 0; x < w; ++x) out[x] += kk * in[x];
    }
  }
}

}  // namespace

void SimulatedCamera::RenderRows(int y0, int y1, ImageF32* out) const {
  const Tracer tracer(scene_, options_);
  const RayLattice& L = *lattice_;
  const int w = out->width, n = options_.samples_per_axis, m = options_.edge_samples_per_axis;
  // Lattice coordinates of every sample column and row, once per render.
  std::vector<LatticeCoord> cols(std::size_t(w) * std::size_t(n));
  std::vector<LatticeCoord> rows(static_cast<std::size_t>(n));
  for (int i = 0; i < w; ++i)
    for (int k = 0; k < n; ++k)
      cols[std::size_t(i * n + k)] = ToLattice(i + (k + 0.5) / n - 0.5, L.step, L.w);
  auto ray_at = [&](const LatticeCoord& cx, const LatticeCoord& cy) {
    return Eigen::Vector3d(L.Interpolate(cx, cy).cast<double>());
  };
  auto radiance = [&](const Eigen::Vector3d& d) {
    return tracer.Radiance(Eigen::Vector3d::Zero(), d, -1, 0, true);
  };
  for (int j = y0; j < y1; ++j) {
    for (int k = 0; k < n; ++k) rows[std::size_t(k)] = ToLattice(j + (k + 0.5) / n - 0.5, L.step, L.h);
    for (int i = 0; i < w; ++i) {
      double sum = 0, lo = 1e30, hi = -1e30;
      for (int b = 0; b < n; ++b) {
        for (int a = 0; a < n; ++a) {
          const double v = radiance(ray_at(cols[std::size_t(i * n + a)], rows[std::size_t(b)]));
          sum += v;
          lo = std::min(lo, v);
          hi = std::max(hi, v);
        }
      }
      double mean = sum / (n * n);
      if (m > n && hi > lo) {
        // An edge crosses this pixel: resample finer for near-exact coverage.
        sum = 0;
        for (int b = 0; b < m; ++b) {
          const LatticeCoord cy = ToLattice(j + (b + 0.5) / m - 0.5, L.step, L.h);
          for (int a = 0; a < m; ++a) {
            sum += radiance(ray_at(ToLattice(i + (a + 0.5) / m - 0.5, L.step, L.w), cy));
          }
        }
        mean = sum / (m * m);
      }
      out->at(i, j) = float(mean * options_.illumination);
    }
  }
}

ImageF32 SimulatedCamera::RenderIrradiance() const {
  PrepareRays();
  const ImagerSize im = model_.imager();
  ImageF32 out(im.width, im.height);
  RenderRows(0, im.height, &out);
  GaussianBlur(options_.blur_sigma_px, &out);
  for (std::size_t p = 0; p < out.pixels.size(); ++p) out.pixels[p] *= vignetting_[p];
  return out;
}

ImageU8 SimulatedCamera::ApplySensor(const ImageF32& irradiance, std::uint64_t seed) const {
  ImageU8 out(irradiance.width, irradiance.height);
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  const float read = float(options_.read_noise_sigma);
  const double gain = options_.electrons_per_grey;
  for (std::size_t p = 0; p < irradiance.pixels.size(); ++p) {
    float v = irradiance.pixels[p];
    if (gain > 0) v += float(std::sqrt(std::max(0.0f, v) / gain)) * normal(rng);
    if (read > 0) v += read * normal(rng);
    out.pixels[p] = std::uint8_t(std::clamp(std::lround(v), 0L, 255L));
  }
  return out;
}

Frame SimulatedCamera::Grab() {
  if (!active_) Activate();
  if (cached_irradiance_.pixels.empty()) cached_irradiance_ = RenderIrradiance();
  Frame f;
  f.sequence = sequence_++;
  f.timestamp_s = double(f.sequence) / options_.frame_rate_hz;
  f.image = ApplySensor(cached_irradiance_, options_.seed + f.sequence);
  return f;
}

TrueCornerViews SimulatedCamera::TrueCorners(int object_index, double margin_px) const {
  if (object_index < 0 || std::size_t(object_index) >= scene_.targets.size()) {
    throw std::out_of_range("TrueCorners: no target " + std::to_string(object_index));
  }
  const Tracer tracer(scene_, options_);
  const SceneTarget& target = scene_.targets[std::size_t(object_index)];
  const int self = object_index;  // surfaces list targets first, in order
  const ImagerSize im = model_.imager();
  auto inside = [&](const Eigen::Vector2d& q) {
    return q.x() >= -0.5 + margin_px && q.y() >= -0.5 + margin_px &&
           q.x() <= im.width - 0.5 - margin_px && q.y() <= im.height - 0.5 - margin_px;
  };
  // Segment a -> b free of every surface but the two skipped ones.
  auto clear = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& b, int skip1, int skip2) {
    const Eigen::Vector3d d = b - a;
    // Nearest() skips one surface; a second query past the first hit lets
    // both be excluded.
    const Tracer::Hit h1 = tracer.Nearest(a, d, skip1, 1 - 1e-9);
    if (h1.surface < 0) return true;
    if (h1.surface != skip2) return false;
    const Tracer::Hit h2 = tracer.Nearest(a + h1.s * d, d, skip2, 1 - h1.s - 1e-9);
    return h2.surface < 0 || h2.surface == skip1;
  };
  TrueCornerViews out;
  const std::vector<Eigen::Vector3d> corners = CornerPoints(target.pattern);
  out.direct.resize(corners.size());
  out.via_mirror.assign(scene_.mirrors.size(), std::vector<CornerView>(corners.size()));
  for (std::size_t c = 0; c < corners.size(); ++c) {
    const Eigen::Vector3d p = target.T_camera_object * corners[c];
    CornerView& v = out.direct[c];
    v.pixel = model_.Project(p);
    v.visible = p.z() > 0 && inside(v.pixel) && clear(Eigen::Vector3d::Zero(), p, self, self);
    for (std::size_t mi = 0; mi < scene_.mirrors.size(); ++mi) {
      const int mirror_surface = int(scene_.targets.size() + mi);
      const MirrorImage img = ImageInMirror(scene_.mirrors[mi], p);
      CornerView& vm = out.via_mirror[mi][c];
      vm.pixel = model_.Project(img.virtual_point);
      vm.visible = img.valid && img.virtual_point.z() > 0 && inside(vm.pixel) &&
                   clear(Eigen::Vector3d::Zero(), img.front_hit, mirror_surface, mirror_surface) &&
                   clear(img.exit_point, p, mirror_surface, self);
    }
  }
  return out;
}

TrueNeedleView SimulatedCamera::TrueNeedle(int needle_index, double margin_px) const {
  if (needle_index < 0 || std::size_t(needle_index) >= scene_.needles.size()) {
    throw std::out_of_range("TrueNeedle: no needle " + std::to_string(needle_index));
  }
  const Tracer tracer(scene_, options_);
  const Needle& needle = scene_.needles[std::size_t(needle_index)];
  const int self = int(scene_.targets.size() + scene_.mirrors.size() + scene_.clutter.size()) +
                   needle_index;
  const ImagerSize im = model_.imager();
  TrueNeedleView out;
  out.axis = Line3{needle.tip_camera, needle.direction_camera.normalized()};
  for (double axial : needle.EdgePositionsMm()) {
    NeedleEdgeView e;
    e.axial_mm = axial;
    e.axis_point_camera = out.axis.point + axial * out.axis.direction;
    // The edge circle meets the plane of the axis and the camera centre
    // at two points; the one towards the camera is seen.
    const Eigen::Vector3d to_camera = -e.axis_point_camera;
    const Eigen::Vector3d across =
        to_camera - to_camera.dot(out.axis.direction) * out.axis.direction;
    e.front_point_camera = e.axis_point_camera + needle.radius_mm() * across.normalized();
    e.to_black = needle.IsBlackAt(axial + 1e-6);
    e.axis_pixel = model_.Project(e.axis_point_camera);
    e.centreline_pixel = model_.Project(e.front_point_camera);
    const Eigen::Vector2d& q = e.centreline_pixel;
    const bool inside = q.x() >= -0.5 + margin_px && q.y() >= -0.5 + margin_px &&
                        q.x() <= im.width - 0.5 - margin_px && q.y() <= im.height - 0.5 - margin_px;
    const Tracer::Hit h = tracer.Nearest(Eigen::Vector3d::Zero(), e.front_point_camera, self,
                                         1 - 1e-9);
    e.visible = e.front_point_camera.z() > 0 && across.norm() > 1e-9 && inside && h.surface < 0;
    out.edges.push_back(e);
  }
  return out;
}

}  // namespace calbench
