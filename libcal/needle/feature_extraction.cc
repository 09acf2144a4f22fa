#include "libcal/needle/feature_extraction.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

#include "libcal/camera/opencv_api.h"
#include "libcal/geometry/fit.h"
#include "libcal/needle/smooth_differentiator.h"

namespace calbench {

double ImageLine2::Distance(const Eigen::Vector2d& q) const {
  const Eigen::Vector2d d = q - point;
  return std::abs(d.x() * direction.y() - d.y() * direction.x());
}

double NeedleHalfWidthPx(const LensModel& lens, const Eigen::Vector3d& axis_camera,
                         const Eigen::Vector3d& direction, double radius_mm) {
  const Eigen::Vector3d across = direction.cross(axis_camera).normalized();
  const Eigen::Vector2d q = lens.Project(axis_camera);
  const Eigen::Vector2d along = (lens.Project(axis_camera + 0.1 * direction) - q).normalized();
  const Eigen::Vector2d side = lens.Project(axis_camera + radius_mm * across) - q;
  return std::abs(along.x() * side.y() - along.y() * side.x());
}

std::vector<Eigen::Vector2d> NeedleExtraction::Points() const {
  std::vector<Eigen::Vector2d> out;
  for (const NeedleEdgePoint& e : edges) out.push_back(e.pixel);
  return out;
}

namespace {

Eigen::Vector2d Normal(const Eigen::Vector2d& u) { return {-u.y(), u.x()}; }

// Bilinear grey level; (x, y) must lie in [0, w-1) x [0, h-1).
float Bilinear(const ImageU8& im, double x, double y) {
  const int x0 = int(x), y0 = int(y);
  const float fx = float(x - x0), fy = float(y - y0);
  const std::uint8_t* p = &im.pixels[std::size_t(y0) * std::size_t(im.width) + std::size_t(x0)];
  const float top = p[0] + fx * (float(p[1]) - float(p[0]));
  const float bottom = p[im.width] + fx * (float(p[im.width + 1]) - float(p[im.width]));
  return top + fy * (bottom - top);
}

// The parameter range [t0, t1] of point + t dir inside the interpolation
// domain [0, w-1) x [0, h-1) (Liang-Barsky); false if it misses.
bool ClipLine(const ImageU8& im, const Eigen::Vector2d& point, const Eigen::Vector2d& dir,
              double* t0, double* t1) {
  double lo = -1e18, hi = 1e18;
  const double lim[2] = {im.width - 1.001, im.height - 1.001};
  for (int a = 0; a < 2; ++a) {
    if (std::abs(dir[a]) < 1e-12) {
      if (point[a] < 0 || point[a] > lim[a]) return false;
      continue;
    }
    double ta = (0 - point[a]) / dir[a], tb = (lim[a] - point[a]) / dir[a];
    if (ta > tb) std::swap(ta, tb);
    lo = std::max(lo, ta);
    hi = std::min(hi, tb);
  }
  *t0 = lo;
  *t1 = hi;
  return hi - lo > 1;
}

// Grey levels at point + (t0 + k) dir, k = 0 .. n-1 (unit steps).
void SampleLine(const ImageU8& im, const Eigen::Vector2d& point, const Eigen::Vector2d& dir,
                double t0, int n, std::vector<float>* values) {
  values->resize(std::size_t(std::max(0, n)));
  double x = point.x() + t0 * dir.x(), y = point.y() + t0 * dir.y();
  for (int k = 0; k < n; ++k, x += dir.x(), y += dir.y()) (*values)[std::size_t(k)] = Bilinear(im, x, y);
}

struct Peak {
  double position = 0;  // sub-sample index
  double height = 0;    // |derivative|
  int sign = 0;         // of the derivative
};

// MATLAB findpeaks on |d| without its distance rule: local maxima at
// least min_height high, exceeding both neighbours by threshold, with
// prominence >= min_prominence. Sorted by position; the position is refined
// by a parabola through the three samples.
std::vector<Peak> FindPeaks(const std::vector<float>& d, int skip, double min_height,
                            double threshold, double min_prominence) {
  const int n = int(d.size());
  auto a = [&](int i) { return std::abs(double(d[std::size_t(i)])); };
  std::vector<Peak> peaks;
  for (int i = std::max(1, skip); i < n - std::max(1, skip); ++i) {
    const double v = a(i);
    if (v < min_height || !(v > a(i - 1)) || !(v >= a(i + 1))) continue;
    if (v - std::max(a(i - 1), a(i + 1)) < threshold) continue;
    // Prominence: the deepest dip on each side before higher ground.
    double left = v, right = v;
    for (int j = i - 1; j >= 0 && a(j) <= v; --j) left = std::min(left, a(j));
    for (int j = i + 1; j < n && a(j) <= v; ++j) right = std::min(right, a(j));
    if (v - std::max(left, right) < min_prominence) continue;
    const double y0 = a(i - 1), y2 = a(i + 1), den = y0 - 2 * v + y2;
    const double offset = den < 0 ? std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5) : 0.0;
    peaks.push_back({i + offset, v, d[std::size_t(i)] > 0 ? 1 : -1});
  }
  return peaks;
}

// findpeaks' minpeakdistance: the peaks thinned so that no two are closer
// than min_distance (the higher wins), sorted by position.
std::vector<Peak> ThinPeaks(const std::vector<Peak>& peaks, double min_distance) {
  std::vector<std::size_t> order(peaks.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t x, std::size_t y) { return peaks[x].height > peaks[y].height; });
  std::vector<Peak> kept;
  for (std::size_t k : order) {
    bool clear = true;
    for (const Peak& q : kept) clear = clear && std::abs(q.position - peaks[k].position) >= min_distance;
    if (clear) kept.push_back(peaks[k]);
  }
  std::sort(kept.begin(), kept.end(),
            [](const Peak& x, const Peak& y) { return x.position < y.position; });
  return kept;
}

// Longest run of consecutive peaks with alternating signs.
int LongestAlternatingRun(const std::vector<Peak>& peaks) {
  int best = peaks.empty() ? 0 : 1, run = best;
  for (std::size_t i = 1; i < peaks.size(); ++i) {
    run = peaks[i].sign != peaks[i - 1].sign ? run + 1 : 1;
    best = std::max(best, run);
  }
  return best;
}

struct Candidate {
  Eigen::Vector2d pixel;
  int sign;               // derivative sign along dir
  Eigen::Vector2d dir;    // the random line it was found on
};

class Extractor {
 public:
  Extractor(const ImageU8& image, const NeedleExtractionOptions& options)
      : im_(image), opt_(options), diff_(options.differentiator_length), rng_(options.seed) {}

  // The peaks of one random line, before the distance rule.
  struct LinePeaks {
    Eigen::Vector2d start, dir;  // sample k is at start + k dir
    std::vector<Peak> peaks;
  };

  // Random lines around `line` (or over the whole image if wide): their
  // on-the-needle peaks, signs along line.direction.
  std::vector<Candidate> Collect(const ImageLine2& line, bool wide, NeedleExtractionDiagnostics* diag) {
    std::uniform_real_distribution<double> unit(-1, 1);
    const int lines = wide ? opt_.wide_search_lines : opt_.num_random_lines;
    std::vector<LinePeaks> sampled;
    for (int l = 0; l < lines; ++l) {
      Eigen::Vector2d p, u;
      if (wide) {
        p = {0.5 * (unit(rng_) + 1) * im_.width, 0.5 * (unit(rng_) + 1) * im_.height};
        const double angle = M_PI * unit(rng_);
        u = {std::cos(angle), std::sin(angle)};
      } else {
        const double delta = opt_.random_angle_rad * unit(rng_);
        const double c = std::cos(delta), s = std::sin(delta);
        u = Eigen::Vector2d(c * line.direction.x() - s * line.direction.y(),
                            s * line.direction.x() + c * line.direction.y());
        p = line.point + opt_.random_offset_px * unit(rng_) * Normal(line.direction);
      }
      if (u.dot(line.direction) < 0) u = -u;  // signs along the reference direction
      double t0, t1;
      if (!ClipLine(im_, p, u, &t0, &t1)) continue;
      const int n = int(t1 - t0);
      SampleLine(im_, p, u, t0, n, &values_);
      diff_.Apply(values_, &deriv_);
      std::vector<Peak> peaks = FindPeaks(deriv_, diff_.half_length(), opt_.min_peak_height,
                                          opt_.peak_threshold, opt_.min_peak_prominence);
      if (int(peaks.size()) >= opt_.min_peaks_per_line) sampled.push_back({p + t0 * u, u, std::move(peaks)});
    }
    std::vector<Candidate> out;
    int on = 0;
    for (const LinePeaks& l : sampled) {
      const std::vector<Peak> peaks = ThinPeaks(l.peaks, opt_.min_peak_distance_px);
      if (!OnNeedle(peaks)) continue;
      ++on;
      for (const Peak& pk : peaks) out.push_back({l.start + pk.position * l.dir, pk.sign, l.dir});
    }
    diag->lines_tried += lines;
    diag->lines_on_needle += on;
    last_fraction_ = double(on) / double(std::max(1, lines));
    return out;
  }

  bool OnNeedle(const std::vector<Peak>& peaks) const {
    return int(peaks.size()) >= opt_.min_peaks_per_line &&
           LongestAlternatingRun(peaks) > opt_.alternating_fraction * double(peaks.size());
  }

  double last_fraction() const { return last_fraction_; }
  const ImageU8& image() const { return im_; }

  // The largest sign * derivative along point + t dir, t in [a, b] (0 if
  // that segment is not inside the image); *at: its t.
  double StrongestStep(const Eigen::Vector2d& point, const Eigen::Vector2d& dir, double a, double b,
                       int sign, double* at = nullptr) {
    const int h = diff_.half_length();
    double t0, t1;
    if (!ClipLine(im_, point, dir, &t0, &t1) || t0 > a - h || t1 < b + h + 1) return 0;
    SampleLine(im_, point, dir, a - h, int(b - a) + 2 * h + 1, &values_);
    diff_.Apply(values_, &deriv_);
    double best = 0;
    for (std::size_t i = std::size_t(h); i + std::size_t(h) < deriv_.size(); ++i) {
      if (sign * double(deriv_[i]) > best) {
        best = sign * double(deriv_[i]);
        if (at) *at = a - h + double(i);
      }
    }
    return best;
  }

  // Across the needle at `point` (normal: across it): the strongest
  // derivative steps near each silhouette, at lateral offsets within
  // [lo, hi] * half_width on either side, as signed derivatives (left: at
  // -offset, right: at +offset). False if the line leaves the image.
  bool SilhouetteSteps(const Eigen::Vector2d& point, const Eigen::Vector2d& normal, double half_width, double lo,
                       double hi, double* left, double* right) {
    const int h = diff_.half_length();
    const double reach = hi * half_width + h + 1;
    double t0, t1;
    if (!ClipLine(im_, point, normal, &t0, &t1) || t0 > -reach || t1 < reach) return false;
    SampleLine(im_, point, normal, -reach, int(2 * reach) + 1, &values_);
    diff_.Apply(values_, &deriv_);
    auto strongest = [&](double a, double b) {
      double best = 0;
      for (int i = int(std::ceil(a + reach)); i <= int(std::floor(b + reach)); ++i) {
        const double v = deriv_[std::size_t(i)];
        if (std::abs(v) > std::abs(best)) best = v;
      }
      return best;
    };
    *left = strongest(-hi * half_width, -lo * half_width);
    *right = strongest(lo * half_width, hi * half_width);
    return true;
  }

  // Derivative peaks near axial position s on lines parallel to `line` at
  // lateral offsets: (offset, sub-pixel axial position, height) of the
  // strongest peak of the wanted sign within +- search of s.
  struct EdgeSample {
    double offset, axial, height;
  };
  std::vector<EdgeSample> ScanEdge(const ImageLine2& line, double s, int sign,
                                   const std::vector<double>& offsets) {
    std::vector<EdgeSample> out;
    const int h = diff_.half_length();
    const int half = int(std::ceil(opt_.fine_search_px)) + h + 1;
    const Eigen::Vector2d& u = line.direction;
    const Eigen::Vector2d nrm = Normal(u);
    for (double o : offsets) {
      const Eigen::Vector2d p = line.point + o * nrm;
      double t0, t1;
      if (!ClipLine(im_, p, u, &t0, &t1)) continue;
      const double a = std::max(t0, s - half), b = std::min(t1, s + half);
      if (b - a < 2 * h + 3) continue;
      SampleLine(im_, p, u, a, int(b - a), &values_);
      diff_.Apply(values_, &deriv_);
      int best = -1;
      double best_v = 0;
      for (int i = h + 1; i + h + 1 < int(deriv_.size()); ++i) {
        const double v = sign * deriv_[std::size_t(i)];
        if (v > best_v && v >= sign * deriv_[std::size_t(i - 1)] && v >= sign * deriv_[std::size_t(i + 1)] &&
            std::abs(a + i - s) <= opt_.fine_search_px) {
          best_v = v;
          best = i;
        }
      }
      if (best < 0) {
        out.push_back({o, s, 0});
        continue;
      }
      const double y0 = sign * deriv_[std::size_t(best - 1)], y2 = sign * deriv_[std::size_t(best + 1)];
      const double den = y0 - 2 * best_v + y2;
      const double off = den < 0 ? std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5) : 0.0;
      out.push_back({o, a + best + off, best_v});
    }
    return out;
  }

 private:
  const ImageU8& im_;
  const NeedleExtractionOptions& opt_;
  SmoothDifferentiator diff_;
  std::mt19937_64 rng_;
  std::vector<float> values_, deriv_;
  double last_fraction_ = 0;
};

// Single-linkage clusters at distance cutoff (MATLAB linkage + cluster
// with criterion 'distance'): the connected components of the graph of
// pairs closer than the cutoff. Returns a label per point.
std::vector<int> SingleLinkage(const std::vector<Candidate>& pts, double cutoff, int* num_labels) {
  const std::size_t n = pts.size();
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&](int i) {
    while (parent[std::size_t(i)] != i) i = parent[std::size_t(i)] = parent[std::size_t(parent[std::size_t(i)])];
    return i;
  };
  // Sorted by x, only pairs within the cutoff in x are compared.
  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](std::size_t a, std::size_t b) { return pts[a].pixel.x() < pts[b].pixel.x(); });
  const double c2 = cutoff * cutoff;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = i + 1; j < n; ++j) {
      const Eigen::Vector2d& a = pts[order[i]].pixel;
      const Eigen::Vector2d& b = pts[order[j]].pixel;
      if (b.x() - a.x() >= cutoff) break;
      if ((a - b).squaredNorm() < c2) parent[std::size_t(find(int(order[i])))] = find(int(order[j]));
    }
  }
  std::vector<int> label(n, -1), root_label(n, -1);
  int next = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const int r = find(int(i));
    if (root_label[std::size_t(r)] < 0) root_label[std::size_t(r)] = next++;
    label[i] = root_label[std::size_t(r)];
  }
  *num_labels = next;
  return label;
}

// Weighted least squares y = c0 + c1 x + c2 x^2 (degree 1 if the x spread is
// too small for a curvature); nullopt for fewer than 2 points.
std::optional<Eigen::Vector3d> FitQuadratic(const std::vector<double>& x, const std::vector<double>& y,
                                            const std::vector<double>& w) {
  const std::size_t n = x.size();
  if (n < 2) return std::nullopt;
  const double spread = *std::max_element(x.begin(), x.end()) - *std::min_element(x.begin(), x.end());
  const int degree = n >= 4 && spread > 3 ? 2 : (spread > 0.5 ? 1 : 0);
  Eigen::MatrixXd A(n, degree + 1);
  Eigen::VectorXd b(n);
  for (std::size_t i = 0; i < n; ++i) {
    const double sw = std::sqrt(w[i]);
    for (int k = 0; k <= degree; ++k) A(Eigen::Index(i), k) = sw * std::pow(x[i], k);
    b(Eigen::Index(i)) = sw * y[i];
  }
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(b);
  Eigen::Vector3d out = Eigen::Vector3d::Zero();
  for (int k = 0; k <= degree; ++k) out[k] = c[k];
  return out;
}

double Eval(const Eigen::Vector3d& c, double x) { return c[0] + x * (c[1] + x * c[2]); }

// A cluster's centre: a quadratic axial(lateral) through its points in the
// frame of `line`, refitted without the points off it by more than
// max(1.5 px, 2.5 rms), evaluated at the middle of their lateral range.
std::optional<Eigen::Vector2d> ClusterCentre(const std::vector<Eigen::Vector2d>& pts,
                                             const ImageLine2& line) {
  const Eigen::Vector2d n = Normal(line.direction);
  std::vector<double> t, s, w(pts.size(), 1.0);
  for (const Eigen::Vector2d& p : pts) {
    t.push_back((p - line.point).dot(n));
    s.push_back((p - line.point).dot(line.direction));
  }
  std::optional<Eigen::Vector3d> c = FitQuadratic(t, s, w);
  if (!c) return std::nullopt;
  double ss = 0;
  for (std::size_t i = 0; i < t.size(); ++i) ss += std::pow(s[i] - Eval(*c, t[i]), 2);
  const double limit = std::max(1.5, 2.5 * std::sqrt(ss / double(t.size())));
  std::vector<double> t2, s2;
  for (std::size_t i = 0; i < t.size(); ++i) {
    if (std::abs(s[i] - Eval(*c, t[i])) <= limit) {
      t2.push_back(t[i]);
      s2.push_back(s[i]);
    }
  }
  c = FitQuadratic(t2, s2, std::vector<double>(t2.size(), 1.0));
  if (!c) return std::nullopt;
  const double mid = 0.5 * (*std::min_element(t2.begin(), t2.end()) + *std::max_element(t2.begin(), t2.end()));
  return line.point + Eval(*c, mid) * line.direction + mid * n;
}

// Total least squares line through points (>= 2), direction along ref.
std::optional<ImageLine2> FitImageLine(const std::vector<Eigen::Vector2d>& pts, const Eigen::Vector2d& ref) {
  if (pts.size() < 2) return std::nullopt;
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const auto& p : pts) mean += p;
  mean /= double(pts.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const auto& p : pts) cov += (p - mean) * (p - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  Eigen::Vector2d d = es.eigenvectors().col(1);
  if (d.dot(ref) < 0) d = -d;
  return ImageLine2{mean, d};
}

struct Edge {
  double axial;  // along the centreline
  int sign;
  Eigen::Vector2d centre;
  int support;
  std::vector<Eigen::Vector2d> members;  // the cluster's candidate points
};

}  // namespace

namespace {

// One attempt from one initial line: stages 2-5. Fills `out` and returns
// true on success; otherwise sets out->no_needle_reason.
class Attempt {
 public:
  Attempt(Extractor* ex, const NeedleExtractionOptions& opt, NeedleExtraction* out)
      : ex_(*ex), opt_(opt), out_(*out), diag_(out->diagnostics) {}

  bool Run(const ImageLine2& initial, bool wide) {
    const int tried_before = diag_.lines_tried, on_before = diag_.lines_on_needle;
    const std::vector<Candidate> cands = ex_.Collect(initial, wide, &diag_);
    diag_.candidate_points.clear();
    for (const Candidate& c : cands) diag_.candidate_points.push_back(c.pixel);
    if (ex_.last_fraction() < opt_.min_on_needle_fraction || cands.empty()) {
      return Fail(std::to_string(diag_.lines_on_needle - on_before) + " of " +
                  std::to_string(diag_.lines_tried - tried_before) +
                  " lines crossed alternating marking edges (" +
                  std::to_string(int(100 * opt_.min_on_needle_fraction)) + " % needed)");
    }
    if (!Cluster(cands)) return false;
    if (!FitCentreline()) return false;
    if (!FineTune()) return false;
    Orient();
    if (DropTipStep()) {
      // Fine-tuned again without it: the needle's middle and line were
      // fitted through the tip's step too.
      const auto tip = std::min_element(edges_.begin(), edges_.end(), [&](const Edge& a, const Edge& b) {
        return (a.centre - diag_.tip_step).squaredNorm() < (b.centre - diag_.tip_step).squaredNorm();
      });
      edges_.erase(tip);
      const std::string rule = diag_.tip_rule;
      if (!FineTune()) return false;
      Orient();
      if (rule == "tip in view") TipTowards(diag_.tip_step);
    }
    if (int(out_.edges.size()) < opt_.min_edge_points) {
      return Fail(std::to_string(out_.edges.size()) + " marking edges besides the needle's tip, " +
                  std::to_string(opt_.min_edge_points) + " needed");
    }
    out_.found = true;
    out_.no_needle_reason.clear();
    return true;
  }

 private:
  bool Fail(const std::string& why) {
    out_.found = false;
    out_.no_needle_reason = why;
    return false;
  }

  // Stage 3 and the cluster centres of stage 4.
  bool Cluster(const std::vector<Candidate>& cands) {
    std::vector<Candidate> pts(cands.begin(),
                               cands.begin() + std::ptrdiff_t(std::min<std::size_t>(cands.size(), kMaxCandidates)));
    int num = 0;
    const std::vector<int> label = SingleLinkage(pts, opt_.cluster_cutoff_px, &num);
    std::vector<std::vector<std::size_t>> members(static_cast<std::size_t>(num));
    for (std::size_t i = 0; i < pts.size(); ++i) members[std::size_t(label[i])].push_back(i);
    std::size_t largest = 0;
    for (const auto& m : members) largest = std::max(largest, m.size());
    diag_.clusters = num;
    // The reference direction: the lines of the largest cluster.
    const auto big = std::max_element(members.begin(), members.end(),
                                      [](const auto& a, const auto& b) { return a.size() < b.size(); });
    ref_ = pts[big->front()].dir;
    const double min_size = std::max(double(opt_.min_cluster_points), opt_.min_cluster_fraction * double(largest));
    edges_.clear();
    for (const auto& m : members) {
      if (double(m.size()) < min_size) continue;
      Eigen::Vector2d mean = Eigen::Vector2d::Zero(), dir = Eigen::Vector2d::Zero();
      int sign = 0;
      std::vector<Eigen::Vector2d> xy;
      for (std::size_t i : m) {
        const double along = pts[i].dir.dot(ref_) < 0 ? -1 : 1;
        mean += pts[i].pixel;
        dir += along * pts[i].dir;
        sign += int(along) * pts[i].sign;
        xy.push_back(pts[i].pixel);
      }
      const ImageLine2 frame{mean / double(m.size()), dir.normalized()};
      const std::optional<Eigen::Vector2d> centre = ClusterCentre(xy, frame);
      if (!centre || sign == 0) continue;
      edges_.push_back({0, sign > 0 ? 1 : -1, *centre, int(m.size()), xy});
      diag_.cluster_centres.push_back(*centre);
    }
    diag_.clusters_kept = int(edges_.size());
    if (int(edges_.size()) < opt_.min_edge_points) {
      return Fail(std::to_string(edges_.size()) + " clusters of marking-edge points, " +
                  std::to_string(opt_.min_edge_points) + " needed");
    }
    return true;
  }

  // Stage 4: the centreline through the centres (the worst centre dropped
  // while it is off by more than max_centre_residual_px), the edges ordered
  // along it, and the longest run of alternating edges kept.
  bool FitCentreline() {
    while (true) {
      std::vector<Eigen::Vector2d> c;
      for (const Edge& e : edges_) c.push_back(e.centre);
      const std::optional<ImageLine2> l = FitImageLine(c, ref_);
      if (!l) return Fail("the marking-edge clusters do not define a line");
      line_ = *l;
      // Each centre may miss the line by max_centre_residual_px or a fifth of
      // its cluster's spread across the needle, whichever is more: a far
      // edge's points crowd to one side of it (the highlight), its centre
      // some px off, and dropping it would split the markings' run.
      std::size_t worst = 0;
      double worst_excess = 0, ss = 0;
      for (std::size_t i = 0; i < edges_.size(); ++i) {
        const double d = line_.Distance(edges_[i].centre);
        ss += d * d;
        const double excess = d / std::max(opt_.max_centre_residual_px, kCentreSpreadFraction * LateralSpread(edges_[i]));
        if (excess > worst_excess) worst_excess = excess, worst = i;
      }
      diag_.centreline_rms_px = std::sqrt(ss / double(edges_.size()));
      if (worst_excess <= 1) break;
      edges_.erase(edges_.begin() + std::ptrdiff_t(worst));
      if (int(edges_.size()) < opt_.min_edge_points) {
        return Fail("the marking-edge clusters do not lie on one line (" + std::to_string(edges_.size()) +
                    " on it, " + std::to_string(opt_.min_edge_points) + " needed)");
      }
    }
    for (Edge& e : edges_) {
      e.axial = (e.centre - line_.point).dot(line_.direction);
      // Signs were taken along ref_; the centreline points the same way.
    }
    std::sort(edges_.begin(), edges_.end(), [](const Edge& a, const Edge& b) { return a.axial < b.axial; });
    KeepLongestAlternatingRun();
    if (int(edges_.size()) < opt_.min_edge_points) {
      return Fail(std::to_string(edges_.size()) + " alternating marking edges on the centreline, " +
                  std::to_string(opt_.min_edge_points) + " needed");
    }
    return true;
  }

  // The extent of an edge's points across line_.
  double LateralSpread(const Edge& e) const {
    const Eigen::Vector2d n = Normal(line_.direction);
    double lo = 1e300, hi = -1e300;
    for (const Eigen::Vector2d& p : e.members) {
      const double t = (p - line_.point).dot(n);
      lo = std::min(lo, t), hi = std::max(hi, t);
    }
    return hi - lo;
  }

  void KeepLongestAlternatingRun() {
    std::size_t best_start = 0, best_len = edges_.empty() ? 0 : 1, start = 0;
    for (std::size_t i = 1; i < edges_.size(); ++i) {
      if (edges_[i].sign == edges_[i - 1].sign) start = i;
      if (i - start + 1 > best_len) best_len = i - start + 1, best_start = start;
    }
    edges_ = std::vector<Edge>(edges_.begin() + std::ptrdiff_t(best_start),
                               edges_.begin() + std::ptrdiff_t(best_start + best_len));
  }

  // Stage 5. Per edge, lines parallel to the centreline find the edge's
  // lateral extent (a marking edge ends at the needle's silhouette; one
  // reaching the scan's end is not on a needle), then lines across the
  // middle of that extent give weighted peak positions, and the quadratic
  // through them at the middle is Q_i.
  bool FineTune() {
    const Eigen::Vector2d n = Normal(line_.direction);
    struct Fine {
      Edge edge;
      double mid, half_width;
    };
    std::vector<Fine> kept;
    for (const Edge& e : edges_) {
      // The scan spans the cluster's lateral range and as much again on
      // either side (>= 20 px), so that it reaches past the silhouette.
      double t_min = 1e300, t_max = -1e300;
      for (const Eigen::Vector2d& p : e.members) {
        const double t = (p - line_.point).dot(n);
        t_min = std::min(t_min, t), t_max = std::max(t_max, t);
      }
      const double margin = std::max(20.0, t_max - t_min);
      std::vector<double> offsets;
      for (double o = std::max(-kMaxScanPx, t_min - margin); o <= std::min(kMaxScanPx, t_max + margin); o += 1) {
        offsets.push_back(o);
      }
      const std::vector<Extractor::EdgeSample> scan = ex_.ScanEdge(line_, e.axial, e.sign, offsets);
      double lo, hi;
      if (!Extent(scan, e.axial, &lo, &hi)) continue;
      kept.push_back({e, 0.5 * (lo + hi), 0.5 * (hi - lo)});
    }
    if (int(kept.size()) < opt_.min_edge_points) {
      return Fail(std::to_string(kept.size()) + " marking edges bounded by a needle's silhouette, " +
                  std::to_string(opt_.min_edge_points) + " needed");
    }
    // The needle's middle along it: a line through the edges' mids (each
    // mid alone carries the noise of two silhouette crossings).
    if (kept.size() >= 3) {
      std::vector<Eigen::Vector2d> mids;
      for (const Fine& f : kept) mids.emplace_back(f.edge.axial, f.mid);
      if (const std::optional<GraphLine2> g = FitGraphLine(mids)) {
        for (const Fine& f : kept) {
          if (std::abs(f.mid - (*g)(f.edge.axial)) > opt_.max_centre_residual_px) {
            return Fail("the marking edges' middles are not on one line");
          }
        }
        for (Fine& f : kept) f.mid = (*g)(f.edge.axial);
      }
    }
    out_.edges.clear();
    half_widths_.clear();
    double width_sum = 0;
    std::vector<Eigen::Vector2d> q;
    for (const Fine& f : kept) {
      const int m = std::max(2, opt_.fine_lines);
      std::vector<double> fine_offsets;
      const double a = opt_.fine_half_width_fraction * f.half_width;
      for (int k = 0; k < m; ++k) fine_offsets.push_back(f.mid - a + 2 * a * k / (m - 1));
      std::vector<double> t, s, w;
      double strength = 0;
      for (const Extractor::EdgeSample& p : ex_.ScanEdge(line_, f.edge.axial, f.edge.sign, fine_offsets)) {
        if (p.height < opt_.min_peak_height) continue;
        t.push_back(p.offset - f.mid);
        s.push_back(p.axial);
        w.push_back(p.height);
        strength += p.height;
      }
      const std::optional<Eigen::Vector3d> c = FitQuadratic(t, s, w);
      if (!c) continue;
      NeedleEdgePoint pt;
      pt.pixel = line_.point + (*c)[0] * line_.direction + f.mid * n;
      pt.to_black = f.edge.sign < 0;
      pt.strength = strength / double(t.size());
      pt.support = f.edge.support;
      pt.half_width_px = f.half_width;
      out_.edges.push_back(pt);
      half_widths_.push_back(f.half_width);
      width_sum += f.half_width;
      q.push_back(pt.pixel);
    }
    if (int(out_.edges.size()) < opt_.min_edge_points) {
      return Fail(std::to_string(out_.edges.size()) + " marking edges survived the fine tuning, " +
                  std::to_string(opt_.min_edge_points) + " needed");
    }
    diag_.needle_half_width_px = width_sum / double(out_.edges.size());
    out_.centreline = *FitImageLine(q, line_.direction);
    // A needle's edge points lie on one line (up to lens distortion) and
    // its width changes smoothly (perspective): the final consistency test.
    double worst = 0;
    for (const Eigen::Vector2d& p : q) worst = std::max(worst, out_.centreline.Distance(p));
    if (worst > opt_.max_centre_residual_px) {
      return Fail("the fine-tuned edge points are up to " + std::to_string(worst) +
                  " px off one line");
    }
    if (!WidthsFollowPerspective()) {
      return Fail("the marking edges' widths differ more than a needle's in perspective");
    }
    KeepRegularlySpacedRun();
    if (int(out_.edges.size()) < opt_.min_edge_points) {
      return Fail(std::to_string(out_.edges.size()) + " regularly spaced marking edges, " +
                  std::to_string(opt_.min_edge_points) + " needed");
    }
    return true;
  }

  // Equal 3-D spacings seen in perspective: between consecutive edges at
  // depths z_i, z_i+1 the image gap is proportional to 1 / (z_i z_i+1), as
  // each half width is to 1 / z_i, so K_i = gap_i / (w_i w_i+1) is one
  // constant along the needle (whatever its depth and angle). A cluster
  // that is no marking edge (clutter on the centreline's extension, a
  // missed edge between two found ones) breaks it: the reference K is the
  // gap's with the most others within max_spacing_ratio of it, and the
  // longest run of consecutive edges whose gaps agree with it is kept (the
  // pose needs consecutive markings).
  void KeepRegularlySpacedRun() {
    const std::size_t n = out_.edges.size();
    if (n < 3) return;
    std::vector<double> k(n - 1);
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const double gap = (out_.edges[i + 1].pixel - out_.edges[i].pixel).norm();
      k[i] = gap / (half_widths_[i] * half_widths_[i + 1]);
    }
    const double r = opt_.max_spacing_ratio;
    auto agrees = [&](double a, double b) { return a <= r * b && b <= r * a; };
    // A marking gap over the needle's width is (spacing / diameter) sin(phi),
    // phi the angle between the needle and the line of sight: gaps longer
    // than the needle side-on allows (texture, strokes) are no markings.
    const double most = kMaxSideOnFactor * opt_.marking_spacing_mm / opt_.needle_diameter_mm;
    for (std::size_t i = 0; i + 1 < n; ++i) {
      const double gap = (out_.edges[i + 1].pixel - out_.edges[i].pixel).norm();
      if (gap > most * 2 * std::sqrt(half_widths_[i] * half_widths_[i + 1])) k[i] = -1;  // agrees with nothing
    }
    std::size_t ref = 0, ref_count = 0;
    for (std::size_t i = 0; i < k.size(); ++i) {
      if (k[i] < 0) continue;
      const std::size_t c = std::size_t(std::count_if(k.begin(), k.end(), [&](double x) { return agrees(x, k[i]); }));
      if (c > ref_count) ref = i, ref_count = c;
    }
    std::size_t best_start = 0, best_len = 1, start = 0;
    for (std::size_t i = 0; i < k.size(); ++i) {
      if (k[i] < 0 || k[ref] < 0 || !agrees(k[i], k[ref])) {
        start = i + 1;
        continue;
      }
      if (i + 2 - start > best_len) best_len = i + 2 - start, best_start = start;
    }
    auto keep = [&](auto& v) {
      v.erase(v.begin() + std::ptrdiff_t(best_start + best_len), v.end());
      v.erase(v.begin(), v.begin() + std::ptrdiff_t(best_start));
    };
    keep(out_.edges);
    keep(half_widths_);
    diag_.spacing_constant = std::max(0.0, k[ref]);
  }

  // The tip in view: the end of the bright needle against the background
  // is a step like a bare-to-black edge (dark beyond it, seen from the
  // needle) and continues the alternation, but a marking edge with black
  // on its tip side bounds a black band, whose other edge lies about one
  // band spacing farther (K extrapolated by the width's perspective). If
  // that window is inside the image and shows no step of the band's sign
  // at tip_partner_fraction of the edge's strength, the needle ends there:
  // the step is its tip, not a marking edge, and it is dropped.
  bool DropTipStep() {
    // The tip end first; unless a hint or the previous frame fixed it, the
    // other end too (perspective can be wrong with few edges): a needle's
    // end in view is its tip (the hub is 20 cm away), which fixes the order.
    if (DropNeedleEnd(true)) return true;
    if (diag_.tip_rule == "perspective" && DropNeedleEnd(false)) {
      diag_.tip_rule = "tip in view";
      return true;
    }
    return false;
  }

  // Orders the edges from the end nearer `tip`.
  void TipTowards(const Eigen::Vector2d& tip) {
    if ((out_.edges.front().pixel - tip).norm() > (out_.edges.back().pixel - tip).norm()) Reverse();
    diag_.tip_rule = "tip in view";
    diag_.tip_side_ambiguous = false;
  }

  // The edges and the centreline the other way round (from the other end).
  void Reverse() {
    std::reverse(out_.edges.begin(), out_.edges.end());
    std::reverse(half_widths_.begin(), half_widths_.end());
    for (NeedleEdgePoint& e : out_.edges) e.to_black = !e.to_black;
    out_.centreline.direction = -out_.centreline.direction;
    out_.centreline.point = out_.edges.front().pixel;
  }

  // tip_end: the first edge (towards the tip), else the last.
  bool DropNeedleEnd(bool tip_end) {
    const std::size_t n = out_.edges.size();
    if (n < 2) return false;
    const std::size_t e = tip_end ? 0 : n - 1, inner = tip_end ? 1 : n - 2;
    // Dark beyond it, seen from the needle: not black-to-bare going outwards.
    if (out_.edges[e].to_black != !tip_end) return false;
    const Eigen::Vector2d out_dir = (tip_end ? -1.0 : 1.0) * out_.centreline.direction;
    const Eigen::Vector2d q0 = out_.edges[e].pixel;
    const double gap = (out_.edges[inner].pixel - q0).norm();
    const double w_ratio = half_widths_[e] / half_widths_[inner];
    const double expected = gap * w_ratio * w_ratio;
    double t0, t1;
    // The partner may be out of view unless the image reaches past where it
    // is expected (by its noise); the window is cut at the border.
    if (!ClipLine(ex_.image(), q0, out_dir, &t0, &t1)) return false;
    if (t1 < kTipWindowSeen * expected) {
      // The partner is beyond the image: a black band's body then still
      // shows up to the border as a dark stripe of the needle's width
      // between its silhouettes; the background beyond the tip does not.
      // Not seen (no room, or a band as dark as its background): the step
      // at the tip end may be the tip, and it is not used. At the other end
      // such a step is kept: it would reorder the edges on no evidence.
      if (!tip_end || BandBodySeen(e, out_dir, expected, t1)) return false;
      diag_.tip_partner_ratio = 0;
      return DropEnd(e);
    }
    const double end = std::min(kTipWindowEnd * expected, t1 - kBorderPx);
    double at = 0;
    double strongest = ex_.StrongestStep(q0, out_dir, kTipWindowStart * expected, end, +1, &at);
    // A band's edge ends at the needle's silhouettes; a background edge in
    // the window (clutter beyond the tip) runs on beside the needle.
    const Eigen::Vector2d nrm = Normal(out_dir), partner = q0 + at * out_dir;
    for (const double side : {-1.0, 1.0}) {
      const Eigen::Vector2d p = partner + side * kBesideFactor * half_widths_[e] * nrm;
      if (ex_.StrongestStep(p, out_dir, -opt_.fine_search_px, opt_.fine_search_px, +1) >= 0.5 * strongest) strongest = 0;
    }
    const double ratio = strongest / std::max(1e-9, out_.edges[e].strength);
    if (tip_end || ratio < diag_.tip_partner_ratio || diag_.tip_partner_ratio == 0) diag_.tip_partner_ratio = ratio;
    if (ratio >= opt_.tip_partner_fraction) return false;
    return DropEnd(e);
  }

  // The band beyond edge e (towards out_dir, its other edge `expected` px
  // away but beyond the image end at t_end): at positions along it, steps of
  // opposite signs at both silhouettes (the needle's half width there, from
  // its measured width within the fine tuning's shortfall) on most of them.
  bool BandBodySeen(std::size_t e, const Eigen::Vector2d& out_dir, double expected, double t_end) {
    const double a = std::max(kBodyStartPx, kBodyStart * expected), b = std::min(kBodyEnd * expected, t_end - kBorderPx);
    if (b - a < kBodyStartPx) return false;
    const Eigen::Vector2d nrm = Normal(out_dir);
    const double w = half_widths_[e];
    // Darker (or brighter) than the background on both sides, the same way
    // at every position: steps above the derivative's noise (a third of
    // min_peak_height: the sensor noise through the differentiator is
    // ~1 grey level per px) of opposite signs at the two silhouettes.
    int darker = 0, brighter = 0, sampled = 0;
    for (int k = 0; k < kBodySamples; ++k) {
      const Eigen::Vector2d p = out_.edges[e].pixel + (a + (b - a) * k / (kBodySamples - 1)) * out_dir;
      double left = 0, right = 0;
      if (!ex_.SilhouetteSteps(p, nrm, w, kSilhouetteLo, kSilhouetteHi, &left, &right)) continue;
      ++sampled;
      if (std::min(std::abs(left), std::abs(right)) < kSilhouetteStepFraction * opt_.min_peak_height || left * right >= 0) continue;
      (left < 0 ? darker : brighter)++;
    }
    // Too few positions with both silhouettes inside the image (the band
    // runs into a corner): no evidence either way, and the edge is kept.
    return sampled < kBodySeen || std::max(darker, brighter) >= kBodySeen;
  }

  // Drops end edge e as the needle's tip.
  bool DropEnd(std::size_t e) {
    const Eigen::Vector2d q0 = out_.edges[e].pixel;
    diag_.tip_step = q0;
    diag_.tip_step_dropped = true;
    out_.edges.erase(out_.edges.begin() + std::ptrdiff_t(e));
    half_widths_.erase(half_widths_.begin() + std::ptrdiff_t(e));
    out_.centreline.point = out_.edges.front().pixel;
    return true;
  }

  // A cylinder's image is about f D / z wide, and along the image of a 3-D
  // line 1/z is an affine function of the image position: the half widths
  // of a needle's edges lie on a line over their axial positions (no ratio
  // bound: a needle at 40 degrees spans depths 2:1 and more). Each may
  // miss it by the silhouette noise (kWidthTolerancePx) plus a fraction
  // for the bevelled look of an edge near the image border.
  bool WidthsFollowPerspective() const {
    std::vector<Eigen::Vector2d> aw;
    for (std::size_t i = 0; i < out_.edges.size(); ++i) {
      aw.emplace_back((out_.edges[i].pixel - out_.centreline.point).dot(out_.centreline.direction), half_widths_[i]);
    }
    const std::optional<GraphLine2> g = FitGraphLine(aw);
    if (!g) return false;
    for (const Eigen::Vector2d& p : aw) {
      const double fit = (*g)(p.x());
      if (fit <= 0 || std::abs(p.y() - fit) > kWidthTolerancePx + kWidthToleranceFraction * fit) return false;
    }
    return true;
  }

  // The contiguous run of offsets around the strongest response whose peak
  // stays above min_peak_height and moves smoothly from line to line (a
  // run reaching the scan's end is no needle's); its ends where the step
  // has fallen to half its height near them.
  bool Extent(const std::vector<Extractor::EdgeSample>& scan, double axial, double* lo, double* hi) const {
    if (scan.size() < 3) return false;
    std::size_t best = 0;
    for (std::size_t i = 0; i < scan.size(); ++i) {
      if (scan[i].height > scan[best].height && std::abs(scan[i].axial - axial) <= opt_.fine_search_px) best = i;
    }
    const double level = opt_.min_peak_height;
    if (scan[best].height < level) return false;
    std::size_t a = best, b = best;
    while (a > 0 && scan[a - 1].height >= level && std::abs(scan[a - 1].axial - scan[a].axial) <= 3) --a;
    while (b + 1 < scan.size() && scan[b + 1].height >= level && std::abs(scan[b + 1].axial - scan[b].axial) <= 3) ++b;
    if (a == 0 || b + 1 == scan.size()) return false;  // not bounded by a silhouette
    if (b - a < 2 * kLimbInsetPx + 2) return false;
    // Each end where the step falls to half its height kLimbInsetPx inside
    // the run (the silhouette, as for any blurred edge, whichever side is
    // darker), searched no farther than one line past the run.
    auto end = [&](std::size_t run_end, int step) {
      const int inside = int(run_end) - step * int(kLimbInsetPx);
      const double level = 0.5 * scan[std::size_t(inside)].height;
      int i = inside;
      while (i != int(run_end) && scan[std::size_t(i + step)].height >= level) i += step;
      const std::size_t o = std::size_t(i + step);
      const double h0 = scan[std::size_t(i)].height, h1 = scan[o].height;
      const double f = h0 > h1 ? (h0 - level) / (h0 - h1) : 0.5;
      return scan[std::size_t(i)].offset + std::clamp(f, 0.0, 1.0) * (scan[o].offset - scan[std::size_t(i)].offset);
    };
    *lo = end(a, -1);
    *hi = end(b, +1);
    return std::isfinite(*lo) && std::isfinite(*hi) && *hi - *lo >= kMinNeedleWidthPx;
  }

  // Tip first: by the caller's hint, the previous frame, or perspective
  // (the tip is the end where the needle looks narrower).
  void Orient() {
    const Eigen::Vector2d dir = out_.centreline.direction;
    bool reverse = false;
    if (opt_.tip_towards.squaredNorm() > 0) {
      diag_.tip_rule = "hint";
      reverse = dir.dot(opt_.tip_towards) > 0;
    } else if (previous_) {
      diag_.tip_rule = "previous";
      reverse = dir.dot(previous_->direction) < 0;
    } else {
      diag_.tip_rule = "perspective";
      // Slope of the half width along the centreline: the tip side is narrower.
      double sa = 0, sw = 0, saa = 0, saw = 0;
      const double k = double(half_widths_.size());
      for (std::size_t i = 0; i < half_widths_.size(); ++i) {
        const double a = (out_.edges[i].pixel - out_.centreline.point).dot(dir);
        sa += a, sw += half_widths_[i], saa += a * a, saw += a * half_widths_[i];
      }
      reverse = (k * saw - sa * sw) < 0;
      // Seen side-on the width hardly changes: below the widths' noise
      // (kTipEvidencePx over the run) the rule is a guess.
      const double span = (out_.edges.back().pixel - out_.edges.front().pixel).norm();
      const double denominator = k * saa - sa * sa;
      const double change = denominator > 0 ? std::abs(k * saw - sa * sw) / denominator * span : 0;
      diag_.tip_side_ambiguous = change < kTipEvidencePx;
    }
    out_.centreline.point = out_.edges.front().pixel;
    if (reverse) Reverse();
  }

 public:
  void set_previous(const std::optional<ImageLine2>& p) { previous_ = p; }

 private:
  static constexpr std::size_t kMaxCandidates = 4000;  // bounds the clustering
  // The change of the half width over the edges' run that tells the tip's
  // side by perspective: 3 x the half widths' noise (~0.3-0.5 px).
  static constexpr double kTipEvidencePx = 1.5;
  static constexpr double kMaxScanPx = 200;           // lateral scan half range
  static constexpr double kMinNeedleWidthPx = 3;
  static constexpr double kWidthTolerancePx = 1.5;
  static constexpr double kWidthToleranceFraction = 0.2;
  static constexpr std::size_t kLimbInsetPx = 2;
  // The tip-side partner of a black band: within this range of the expected
  // band spacing (the spacing's noise and a marking length that differs
  // from the gap beside it).
  // The measured width's and gap's noise over a side-on needle's ratio.
  static constexpr double kMaxSideOnFactor = 1.25;
  static constexpr double kTipWindowStart = 0.6, kTipWindowEnd = 1.4, kTipWindowSeen = 1.15;
  static constexpr double kBorderPx = 6;
  // A band's body beyond its edge: sampled from kBodyStart (>= kBodyStartPx,
  // past the step's blur) to kBodyEnd of its expected length; its
  // silhouettes searched between kSilhouetteLo and kSilhouetteHi of the
  // measured half width (which falls 0-30 % short of the silhouette).
  static constexpr double kBodyStart = 0.15, kBodyEnd = 0.85, kBodyStartPx = 6;
  static constexpr double kSilhouetteLo = 0.7, kSilhouetteHi = 1.6;
  static constexpr int kBodySamples = 5, kBodySeen = 3;
  static constexpr double kSilhouetteStepFraction = 1.0 / 3;
  // Beside the needle: this many (measured) half widths off its centreline.
  static constexpr double kBesideFactor = 2;
  static constexpr double kCentreSpreadFraction = 0.2;  // the differentiator's reach inside the image

  Extractor& ex_;
  const NeedleExtractionOptions& opt_;
  NeedleExtraction& out_;
  NeedleExtractionDiagnostics& diag_;
  std::optional<ImageLine2> previous_;
  Eigen::Vector2d ref_ = Eigen::Vector2d::UnitX();
  std::vector<Edge> edges_;
  ImageLine2 line_;
  std::vector<double> half_widths_;
};

// Distinct strongest Hough lines (near-duplicates within 3 degrees and
// 15 px merged), as point + direction.
std::vector<ImageLine2> HoughCandidates(const ImageU8& image, const NeedleExtractionOptions& opt) {
  const int min_votes = std::max(10, std::min(image.width, image.height) / (4 * std::max(1, opt.hough_downscale)));
  const std::vector<HoughLine> raw =
      CannyHoughLines(image, opt.canny_low, opt.canny_high, opt.hough_downscale, min_votes, 200);
  std::vector<HoughLine> distinct;
  for (const HoughLine& h : raw) {
    bool dup = false;
    for (const HoughLine& d : distinct) {
      double dt = std::abs(h.theta - d.theta), dr = std::abs(h.rho - d.rho);
      if (dt > M_PI / 2) dt = M_PI - dt, dr = std::abs(h.rho + d.rho);  // theta wraps with rho's sign
      dup = dup || (dt < 3 * M_PI / 180 && dr < 15);
    }
    if (!dup) distinct.push_back(h);
    if (int(distinct.size()) >= opt.hough_candidates) break;
  }
  std::vector<ImageLine2> out;
  for (const HoughLine& h : distinct) {
    const Eigen::Vector2d nrm(std::cos(h.theta), std::sin(h.theta));
    out.push_back({h.rho * nrm, Eigen::Vector2d(-nrm.y(), nrm.x())});
  }
  return out;
}

}  // namespace

NeedleExtraction ExtractNeedleFeatures(const ImageU8& image, const NeedleExtractionOptions& options,
                                       const std::optional<ImageLine2>& previous) {
  NeedleExtraction out;
  if (const std::string why = ImageSearchRefusal(image); !why.empty()) {
    out.no_needle_reason = "image not searched: " + why;
    return out;
  }
  Extractor ex(image, options);
  auto attempt = [&](const ImageLine2& line, bool wide, const std::string& source) {
    out.diagnostics.initial_source = source;
    out.diagnostics.cluster_centres.clear();
    Attempt a(&ex, options, &out);
    a.set_previous(previous);
    const bool found = a.Run(line, wide);
    out.diagnostics.attempts.push_back(source + ": " + (found ? "found" : out.no_needle_reason));
    return found;
  };
  if (previous && attempt(*previous, false, "previous")) return out;
  try {
    out.diagnostics.hough_lines = HoughCandidates(image, options);
  } catch (const OpenCvError& e) {
    out.diagnostics.hough_lines.clear();  // the wide search still runs
  }
  for (const ImageLine2& line : out.diagnostics.hough_lines) {
    if (attempt(line, false, "hough")) return out;
  }
  out.diagnostics.wide_search = true;
  if (attempt(ImageLine2{}, true, "wide")) return out;
  out.diagnostics.initial_source.clear();
  out.edges.clear();
  return out;
}

}  // namespace calbench

