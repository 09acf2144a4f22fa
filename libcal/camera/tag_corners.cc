#include "libcal/camera/tag_corners.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <vector>

namespace calbench {
namespace {

constexpr double kInvSqrt2Pi = 0.39894228040143267794;

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }
double PhiDensity(double x) { return kInvSqrt2Pi * std::exp(-0.5 * x * x); }

Eigen::Vector2d Perp(const Eigen::Vector2d& v) { return {-v.y(), v.x()}; }

// A straight line as a point and a unit normal: SignedDistance > 0 on the
// normal's side.
struct Line {
  Eigen::Vector2d point;
  Eigen::Vector2d normal;
  double SignedDistance(const Eigen::Vector2d& p) const { return (p - point).dot(normal); }
};

// A line through a and b whose normal points to the side of `towards`.
Line LineThrough(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& towards) {
  Line l{a, Perp(b - a).normalized()};
  if (l.SignedDistance(towards) < 0) l.normal = -l.normal;
  return l;
}

// The tag plane's projective map from the unit square (tag frame, corner k
// at kUnitSquare[k]) to the image: it places the tag's inner border and the
// end of the white gap, which perspective shrinks unevenly.
const std::array<Eigen::Vector2d, 4> kUnitSquare = {
    Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 0), Eigen::Vector2d(1, 1), Eigen::Vector2d(0, 1)};

struct Homography {
  Eigen::Matrix3d H;
  Eigen::Vector2d operator()(const Eigen::Vector2d& p) const {
    const Eigen::Vector3d q = H * p.homogeneous();
    return q.hnormalized();
  }
};

Homography UnitSquareTo(const std::array<Eigen::Vector2d, 4>& c) {
  Eigen::Matrix<double, 8, 8> A;
  Eigen::Matrix<double, 8, 1> b;
  for (int k = 0; k < 4; ++k) {
    const double x = kUnitSquare[std::size_t(k)].x(), y = kUnitSquare[std::size_t(k)].y();
    const double u = c[std::size_t(k)].x(), v = c[std::size_t(k)].y();
    A.row(2 * k) << x, y, 1, 0, 0, 0, -u * x, -u * y;
    A.row(2 * k + 1) << 0, 0, 0, x, y, 1, -v * x, -v * y;
    b(2 * k) = u;
    b(2 * k + 1) = v;
  }
  const Eigen::Matrix<double, 8, 1> h = A.fullPivLu().solve(b);
  Homography out;
  out.H << h(0), h(1), h(2), h(3), h(4), h(5), h(6), h(7), 1;
  return out;
}

// One edge's curve in the frame of the straight edge between two initial
// corners: the point at along-edge coordinate s is
// origin + s u + f(s) n, n the outward normal, f quadratic in the
// normalised coordinate (s - s_mid) / s_half (conditioning).
struct EdgeCurve {
  Eigen::Vector2d origin, u, n;
  double length = 0;
  double s_mid = 0, s_half = 1;
  double a0 = 0, a1 = 0, a2 = 0;

  double Normalised(double s) const { return (s - s_mid) / s_half; }
  double Offset(double s) const {
    const double x = Normalised(s);
    return a0 + x * (a1 + x * a2);
  }
  double Slope(double s) const { return (a1 + 2 * a2 * Normalised(s)) / s_half; }
  Eigen::Vector2d Point(double s) const { return origin + s * u + Offset(s) * n; }
  Eigen::Vector2d Tangent(double s) const { return u + Slope(s) * n; }
};

// A band pixel in its edge's frame: along-edge s, outward offset t from the
// straight edge, grey value.
struct Sample {
  double s, t, value;
};

struct EdgeFit {
  EdgeCurve curve;
  double sigma = 0;
  double contrast = 0;      // W - B at the middle of the edge
  double residual_ss = 0;   // sum of squared residuals
  int num_samples = 0;
};

// The four edges' geometry from the current corner estimates.
struct TagGeometry {
  std::array<Eigen::Vector2d, 4> corners;
  Eigen::Vector2d centre;
  Homography H;
};

TagGeometry MakeGeometry(const std::array<Eigen::Vector2d, 4>& corners) {
  TagGeometry g{corners, Eigen::Vector2d::Zero(), UnitSquareTo(corners)};
  g.centre = g.H(Eigen::Vector2d(0.5, 0.5));
  return g;
}

// Straight frame of edge k (corner k to corner k + 1), normal outwards.
EdgeCurve StraightEdge(const TagGeometry& g, int k) {
  const Eigen::Vector2d& a = g.corners[std::size_t(k)];
  const Eigen::Vector2d& b = g.corners[std::size_t((k + 1) % 4)];
  EdgeCurve e;
  e.origin = a;
  e.length = (b - a).norm();
  e.u = (b - a) / e.length;
  e.n = Perp(e.u);
  if ((g.centre - a).dot(e.n) > 0) e.n = -e.n;
  e.s_mid = e.length / 2;
  e.s_half = e.length / 2;
  return e;
}

// Image line of the tag-frame line parallel to edge k at `depth` (in tag
// edges) inside the tag (negative: outside), normal towards the edge.
Line TagFrameLine(const TagGeometry& g, int k, double depth) {
  const Eigen::Vector2d& P = kUnitSquare[std::size_t(k)];
  const Eigen::Vector2d& Q = kUnitSquare[std::size_t((k + 1) % 4)];
  const Eigen::Vector2d inward = (Eigen::Vector2d(0.5, 0.5) - 0.5 * (P + Q)).normalized();
  const Eigen::Vector2d a = g.H(P + depth * inward), b = g.H(Q + depth * inward);
  const Eigen::Vector2d towards_edge = g.H(0.5 * (P + Q) + (depth - (depth > 0 ? 1e-3 : -1e-3)) * inward);
  return LineThrough(a, b, towards_edge);
}

// The pixels whose grey level depends on edge k only: between the inner
// border edge and the end of the white gap, away from the adjacent outer
// edges, each by the guard; within the band around the current curve.
std::vector<Sample> SelectBand(const ImageU8& image, const TagGeometry& g, int k,
                               const EdgeCurve& curve, double sigma, const TagCornerOptions& o) {
  const double guard = o.level_guard_sigmas * sigma;
  const double end_guard = std::max(o.min_corner_guard_px, o.corner_guard_sigmas * sigma);
  const double half_band = std::max(4.0 * sigma, 2.5);
  const Line inner = TagFrameLine(g, k, o.border_fraction);
  const Line gap_end = TagFrameLine(g, k, -o.gap_fraction);
  const Eigen::Vector2d& c_prev = g.corners[std::size_t((k + 3) % 4)];
  const Eigen::Vector2d& c0 = g.corners[std::size_t(k)];
  const Eigen::Vector2d& c1 = g.corners[std::size_t((k + 1) % 4)];
  const Eigen::Vector2d& c_next = g.corners[std::size_t((k + 2) % 4)];
  const Line before = LineThrough(c_prev, c0, g.centre);
  const Line after = LineThrough(c1, c_next, g.centre);

  // Bounding box of the band: the edge's ends pushed out by the band.
  const double reach = half_band + 1;
  const Eigen::Vector2d lo = c0.cwiseMin(c1) - Eigen::Vector2d::Constant(reach);
  const Eigen::Vector2d hi = c0.cwiseMax(c1) + Eigen::Vector2d::Constant(reach);
  const int x0 = std::max(1, int(std::floor(lo.x()))), x1 = std::min(image.width - 2, int(std::ceil(hi.x())));
  const int y0 = std::max(1, int(std::floor(lo.y()))), y1 = std::min(image.height - 2, int(std::ceil(hi.y())));
  std::vector<Sample> out;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const Eigen::Vector2d p(x, y);
      const double s = (p - curve.origin).dot(curve.u);
      const double t = (p - curve.origin).dot(curve.n);
      if (std::abs(t - curve.Offset(s)) > half_band) continue;
      if (inner.SignedDistance(p) < guard || gap_end.SignedDistance(p) < guard) continue;
      if (before.SignedDistance(p) < end_guard || after.SignedDistance(p) < end_guard) continue;
      out.push_back({s, t, double(image.at(x, y))});
    }
  }
  return out;
}

// Enough pixels on both sides of the edge all along it: a band cut by the
// image border, or a border cell too thin for the guard, fails here.
bool CoversEdge(const std::vector<Sample>& samples, const EdgeCurve& curve, double sigma,
                const TagCornerOptions& o) {
  const double end_guard = std::max(o.min_corner_guard_px, o.corner_guard_sigmas * sigma);
  const double span = curve.length - 2 * end_guard;
  if (span < 4) return false;
  constexpr int kBins = 4;
  std::array<int, kBins> black{}, white{};
  for (const Sample& p : samples) {
    const int bin = int(std::floor((p.s - end_guard) / span * kBins));
    if (bin < 0 || bin >= kBins) continue;
    const double d = p.t - curve.Offset(p.s);
    if (d < -sigma) ++black[std::size_t(bin)];
    if (d > sigma) ++white[std::size_t(bin)];
  }
  for (int b = 0; b < kBins; ++b) {
    if (black[std::size_t(b)] < 3 || white[std::size_t(b)] < 3) return false;
  }
  return true;
}

// Parameters: a0 a1 a2 (curve), b0 b1 (black), w0 w1 (white), sigma.
using Params = Eigen::Matrix<double, 8, 1>;

double Model(const Params& x, double sn, double t, Eigen::Matrix<double, 8, 1>* jacobian) {
  const double f = x(0) + sn * (x(1) + sn * x(2));
  const double black = x(3) + x(4) * sn, white = x(5) + x(6) * sn;
  const double sigma = x(7);
  const double z = (t - f) / sigma;
  const double P = Phi(z), dP = PhiDensity(z);
  if (jacobian) {
    const double d_f = -(white - black) * dP / sigma;
    *jacobian << d_f, d_f * sn, d_f * sn * sn, 1 - P, (1 - P) * sn, P, P * sn,
        -(white - black) * dP * z / sigma;
  }
  return black + (white - black) * P;
}

// Levenberg-Marquardt on the blurred-step model over the samples that
// `use` keeps. Returns false if it does not converge to a sane blur.
bool FitStep(const std::vector<Sample>& samples, const std::vector<char>& use, const EdgeCurve& frame,
             bool curved, Params* x, double* residual_ss) {
  auto cost = [&](const Params& p) {
    double ss = 0;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (!use[i]) continue;
      const double r = samples[i].value - Model(p, frame.Normalised(samples[i].s), samples[i].t, nullptr);
      ss += r * r;
    }
    return ss;
  };
  double lambda = 1e-3, current = cost(*x);
  for (int iter = 0; iter < 50; ++iter) {
    Eigen::Matrix<double, 8, 8> JtJ = Eigen::Matrix<double, 8, 8>::Zero();
    Eigen::Matrix<double, 8, 1> Jtr = Eigen::Matrix<double, 8, 1>::Zero(), J;
    for (std::size_t i = 0; i < samples.size(); ++i) {
      if (!use[i]) continue;
      const double r = samples[i].value - Model(*x, frame.Normalised(samples[i].s), samples[i].t, &J);
      if (!curved) J(2) = 0;
      JtJ.selfadjointView<Eigen::Lower>().rankUpdate(J);
      Jtr += J * r;
    }
    JtJ = JtJ.selfadjointView<Eigen::Lower>();
    bool improved = false;
    for (int tries = 0; tries < 10 && !improved; ++tries) {
      Eigen::Matrix<double, 8, 8> A = JtJ;
      A.diagonal() *= 1 + lambda;
      if (!curved) A(2, 2) = 1;
      const Params step = A.ldlt().solve(Jtr);
      Params next = *x + step;
      if (!(next(7) > 0.05)) {
        lambda *= 10;
        continue;
      }
      const double c = cost(next);
      if (c < current) {
        *x = next;
        const bool converged = step.head<3>().cwiseAbs().maxCoeff() < 1e-6 && current - c < 1e-9 * current;
        current = c;
        lambda = std::max(lambda / 10, 1e-9);
        improved = true;
        if (converged) iter = 50;
      } else {
        lambda *= 10;
      }
    }
    if (!improved) break;  // at the minimum to numerical precision
  }
  *residual_ss = current;
  return std::isfinite(current) && (*x)(7) > 0.1;
}

// Fits edge k's curve, rejecting outlier pixels once (a speck of dirt, a
// neighbour's pixel that slipped past the guards).
std::optional<EdgeFit> FitEdge(const ImageU8& image, const TagGeometry& g, int k, double sigma,
                               const TagCornerOptions& o) {
  EdgeCurve curve = StraightEdge(g, k);
  const std::vector<Sample> samples = SelectBand(image, g, k, curve, sigma, o);
  if (samples.size() < 40 || !CoversEdge(samples, curve, sigma, o)) return std::nullopt;
  double s_min = 1e300, s_max = -1e300, black = 0, white = 0;
  int n_black = 0, n_white = 0;
  for (const Sample& p : samples) {
    s_min = std::min(s_min, p.s);
    s_max = std::max(s_max, p.s);
    if (p.t < -1.5 * sigma) black += p.value, ++n_black;
    if (p.t > 1.5 * sigma) white += p.value, ++n_white;
  }
  if (n_black == 0 || n_white == 0) return std::nullopt;
  curve.s_mid = 0.5 * (s_min + s_max);
  curve.s_half = std::max(0.5 * (s_max - s_min), 1.0);
  const bool curved = o.fit_curvature && curve.length >= o.min_curved_edge_px;
  Params x;
  x << 0, 0, 0, black / n_black, 0, white / n_white, 0, sigma;
  std::vector<char> use(samples.size(), 1);
  double ss = 0;
  if (!FitStep(samples, use, curve, curved, &x, &ss)) return std::nullopt;
  // Robust scale from the median absolute residual; quantisation alone
  // leaves ~0.3 grey levels, hence the floor.
  std::vector<double> abs_r(samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) {
    abs_r[i] = std::abs(samples[i].value - Model(x, curve.Normalised(samples[i].s), samples[i].t, nullptr));
  }
  std::vector<double> sorted = abs_r;
  std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
  const double scale = std::max(1.4826 * sorted[sorted.size() / 2], 0.5);
  int rejected = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    if (abs_r[i] > 4 * scale) use[i] = 0, ++rejected;
  }
  if (rejected > 0) {
    if (int(samples.size()) - rejected < 40) return std::nullopt;
    if (!FitStep(samples, use, curve, curved, &x, &ss)) return std::nullopt;
  }
  EdgeFit fit;
  curve.a0 = x(0);
  curve.a1 = x(1);
  curve.a2 = x(2);
  fit.curve = curve;
  fit.sigma = x(7);
  fit.contrast = x(5) - x(3);
  fit.residual_ss = ss;
  fit.num_samples = int(samples.size()) - rejected;
  return fit;
}

// An edge fit that can be trusted: dark inside, a plausible blur, and a
// curve that bends by no more than lens distortion could.
bool Plausible(const EdgeFit& e, const TagCornerOptions& o) {
  if (!(e.contrast > 10)) return false;
  if (!(e.sigma > 0.15 && e.sigma < 5)) return false;
  const double sagitta = std::abs(e.curve.a2);
  return sagitta < std::max(1.0, 0.02 * e.curve.length) &&
         std::abs(e.curve.Offset(0)) < o.max_corner_shift_px &&
         std::abs(e.curve.Offset(e.curve.length)) < o.max_corner_shift_px;
}

// Where the end of curve a meets the start of curve b, by Newton from the
// initial corner.
std::optional<Eigen::Vector2d> Intersect(const EdgeCurve& a, const EdgeCurve& b) {
  double sa = a.length, sb = 0;
  for (int iter = 0; iter < 20; ++iter) {
    const Eigen::Vector2d F = a.Point(sa) - b.Point(sb);
    Eigen::Matrix2d J;
    J.col(0) = a.Tangent(sa);
    J.col(1) = -b.Tangent(sb);
    if (std::abs(J.determinant()) < 1e-3) return std::nullopt;  // near-parallel edges
    const Eigen::Vector2d step = J.inverse() * F;
    sa -= step(0);
    sb -= step(1);
    if (step.norm() < 1e-9) break;
  }
  const Eigen::Vector2d p = a.Point(sa);
  if (!p.allFinite()) return std::nullopt;
  return p;
}

}  // namespace

std::optional<RefinedTagCorners> RefineTagCorners(const ImageU8& image,
                                                  const std::array<Eigen::Vector2d, 4>& initial,
                                                  const TagCornerOptions& options) {
  RefinedTagCorners out{initial, options.initial_blur_sigma_px, 0};
  for (int round = 0; round < std::max(options.rounds, 1); ++round) {
    const TagGeometry g = MakeGeometry(out.corners);
    std::array<EdgeFit, 4> edges;
    double sigma_sum = 0, ss = 0;
    int n = 0;
    for (int k = 0; k < 4; ++k) {
      const std::optional<EdgeFit> e = FitEdge(image, g, k, out.blur_sigma_px, options);
      if (!e || !Plausible(*e, options)) return std::nullopt;
      edges[std::size_t(k)] = *e;
      sigma_sum += e->sigma;
      ss += e->residual_ss;
      n += e->num_samples;
    }
    for (int k = 0; k < 4; ++k) {
      const std::optional<Eigen::Vector2d> c =
          Intersect(edges[std::size_t((k + 3) % 4)].curve, edges[std::size_t(k)].curve);
      if (!c || (*c - initial[std::size_t(k)]).norm() > options.max_corner_shift_px) return std::nullopt;
      out.corners[std::size_t(k)] = *c;
    }
    out.blur_sigma_px = sigma_sum / 4;
    out.residual_grey = std::sqrt(ss / std::max(n, 1));
  }
  return out;
}

}  // namespace calbench
