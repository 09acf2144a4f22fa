#include "libcal/intrinsics/corners_vnl.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

namespace calbench {
namespace {

std::optional<double> ParseNumber(const std::string& s) {
  double v = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

// The weight of a level column: 2^-level, 0 for '-' or a negative level
// (missing, as mrcal reads it); a fractional level is truncated as mrcal's
// int(level) does.
double LevelWeight(const std::string& field, const std::string& source, int line) {
  if (field == "-") return 0.0;
  const auto level = ParseNumber(field);
  if (!level) {
    throw CornersFileError(source, line, "level must be a number or '-', got '" + field + "'");
  }
  if (*level < 0) return 0.0;
  if (*level >= kMaxCornerLevel + 1) {
    throw CornersFileError(source, line,
                           "level " + field + " is not a decimation level (0.." +
                               std::to_string(kMaxCornerLevel) +
                               "; weight = 2^-level; '-' or negative = corner not detected)");
  }
  return std::ldexp(1.0, -int(*level));
}

void CheckOnImager(const Eigen::Vector2d& q, ImagerSize imager, const std::string& source,
                   int line) {
  const double xmax = imager.width - 1 + kCornerImagerMarginPx;
  const double ymax = imager.height - 1 + kCornerImagerMarginPx;
  if (q.x() <= xmax && q.y() <= ymax) return;
  std::ostringstream s;
  s << "corner (" << q.x() << ", " << q.y() << ") lies off the " << imager.width << "x"
    << imager.height << " imager (x <= " << xmax << ", y <= " << ymax
    << "); wrong --imagersize, or not this camera's corners?";
  throw CornersFileError(source, line, s.str());
}

// Accumulates the lines of one view.
struct Pending {
  std::string filename;
  int first_line = 0;
  BoardDetection d;
};

void Finish(Pending* p, int num_corners, const std::string& source,
            std::vector<CornersVnlView>* out) {
  if (p->filename.empty()) return;
  const int n = int(p->d.pixels.size());
  if (n == 1 && !p->d.IsValid(0)) {
    out->push_back({p->filename, std::nullopt});
  } else if (n == num_corners) {
    if (p->d.NumValid() == 0) out->push_back({p->filename, std::nullopt});
    else out->push_back({p->filename, std::move(p->d)});
  } else {
    throw CornersFileError(source, p->first_line,
                           "view " + p->filename + " has " + std::to_string(n) +
                               " corner lines, expected " + std::to_string(num_corners) +
                               " (or one '- -' line for no detection)");
  }
}

}  // namespace

std::vector<CornersVnlView> ReadCornersVnl(std::istream& in, int num_corners, ImagerSize imager,
                                           const std::string& source) {
  std::vector<CornersVnlView> out;
  Pending p;
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    std::istringstream fields(line);
    std::vector<std::string> f;
    for (std::string s; fields >> s;) f.push_back(s);
    if (f.empty() || f[0][0] == '#') continue;
    if (f.size() != 3 && f.size() != 4) {
      throw CornersFileError(source, number,
                             "expected 'filename x y [level]', got " + std::to_string(f.size()) +
                                 " fields");
    }
    if (f[0] != p.filename) {
      Finish(&p, num_corners, source, &out);
      p = Pending{f[0], number, {}};
      p.d.imager = imager;
    }
    Eigen::Vector2d q(-1, -1);
    double weight = 0;
    if (f[1] != "-" && f[2] != "-") {
      const auto x = ParseNumber(f[1]), y = ParseNumber(f[2]);
      if (!x || !y) {
        throw CornersFileError(source, number, "x and y must be numbers or '-', got '" + f[1] +
                                                   "' '" + f[2] + "'");
      }
      q = {*x, *y};
      weight = f.size() == 4 ? LevelWeight(f[3], source, number) : 1.0;
      if (q.x() < 0 || q.y() < 0) weight = 0;  // mrcal's convention for missing
      if (weight > 0 && imager.width > 0) CheckOnImager(q, imager, source, number);
    }
    p.d.pixels.push_back(q);
    p.d.weights.push_back(weight);
  }
  Finish(&p, num_corners, source, &out);
  if (out.empty()) {
    throw CornersFileError(source, 0, "has no corner lines (empty, or comments only)");
  }
  return out;
}

std::vector<CornersVnlView> ReadCornersVnlFile(const std::string& path, int num_corners,
                                               ImagerSize imager) {
  if (std::filesystem::is_directory(path)) {
    throw CornersFileError(path, 0, "is a directory; give the corners.vnl file itself");
  }
  std::ifstream in(path);
  if (!in) throw CornersFileError(path, 0, "cannot be opened");
  return ReadCornersVnl(in, num_corners, imager, path);
}

void WriteCornersVnl(std::ostream& out, const std::vector<CornersVnlView>& views,
                     int num_corners) {
  out << "# filename x y level\n" << std::setprecision(10);
  for (const auto& v : views) {
    if (!v.detection) {
      out << v.filename << " - -\n";
      continue;
    }
    for (int i = 0; i < num_corners; ++i) {
      const std::size_t k = std::size_t(i);
      if (!v.detection->IsValid(k)) {
        out << v.filename << " - - -\n";
        continue;
      }
      const int level = int(std::lround(-std::log2(v.detection->weights[k])));
      out << v.filename << ' ' << v.detection->pixels[k].x() << ' ' << v.detection->pixels[k].y()
          << ' ' << std::max(0, level) << '\n';
    }
  }
}

}  // namespace calbench
