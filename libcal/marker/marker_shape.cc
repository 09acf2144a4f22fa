#include "libcal/marker/marker_shape.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>

#include "libcal/io/document_error.h"

namespace calbench {
namespace {

constexpr double kTwoPi = 2 * std::numbers::pi;
// A jump smaller than this (mm) is a continuous join, not a discontinuity.
constexpr double kJumpTolerance = 1e-9;
// Piece ends in a file may be written with 16 digits; an end this close to
// 2 pi is 2 pi.
constexpr double kTurnTolerance = 1e-9;
constexpr std::size_t kMaxPolyTerms = 8;
constexpr std::size_t kMaxHarmonics = 64;

// Evaluates sum_k c_k d^m/dtheta^m cos(k theta) + s_k d^m/dtheta^m sin(k theta)
// for m = 0, 1, 2, with the harmonics from the angle-addition recurrence.
double Fourier(const RidgeCurve& c, double theta, int derivative) {
  const std::size_t harmonics = std::max(c.cos.size(), c.sin.size());
  if (harmonics == 0) return 0;
  const double c1 = std::cos(theta), s1 = std::sin(theta);
  double ck = 1, sk = 0, sum = 0;
  for (std::size_t k = 1; k <= harmonics; ++k) {
    const double next_c = ck * c1 - sk * s1;
    sk = sk * c1 + ck * s1;
    ck = next_c;
    const double a = k <= c.cos.size() ? c.cos[k - 1] : 0;
    const double b = k <= c.sin.size() ? c.sin[k - 1] : 0;
    const double kk = static_cast<double>(k);
    switch (derivative) {
      case 0: sum += a * ck + b * sk; break;
      case 1: sum += kk * (b * ck - a * sk); break;
      default: sum -= kk * kk * (a * ck + b * sk); break;
    }
  }
  return sum;
}

double Polynomial(const std::vector<double>& p, double theta, int derivative) {
  double sum = 0;
  for (std::size_t j = p.size(); j-- > static_cast<std::size_t>(derivative);) {
    double factor = 1;
    for (int m = 0; m < derivative; ++m) factor *= static_cast<double>(j - m);
    sum = sum * theta + factor * p[j];
  }
  return sum;
}

using Eval = double (RidgeCurve::*)(double) const;

Eigen::VectorXd EvalPiece(const ShapePiece& piece, double theta, Eval eval) {
  Eigen::VectorXd f(static_cast<Eigen::Index>(piece.ridges.size()));
  for (std::size_t i = 0; i < piece.ridges.size(); ++i) {
    f[static_cast<Eigen::Index>(i)] = (piece.ridges[i].*eval)(theta);
  }
  return f;
}

}  // namespace

double RidgeCurve::Value(double theta) const { return Polynomial(poly, theta, 0) + Fourier(*this, theta, 0); }
double RidgeCurve::Derivative(double theta) const {
  return Polynomial(poly, theta, 1) + Fourier(*this, theta, 1);
}
double RidgeCurve::SecondDerivative(double theta) const {
  return Polynomial(poly, theta, 2) + Fourier(*this, theta, 2);
}

void RidgeCurve::Jet(double theta, double& value, double& derivative, double& second) const {
  value = Polynomial(poly, theta, 0);
  derivative = Polynomial(poly, theta, 1);
  second = Polynomial(poly, theta, 2);
  const std::size_t harmonics = std::max(cos.size(), sin.size());
  if (harmonics == 0) return;
  const double c1 = std::cos(theta), s1 = std::sin(theta);
  double ck = 1, sk = 0;
  for (std::size_t k = 1; k <= harmonics; ++k) {
    const double next_c = ck * c1 - sk * s1;
    sk = sk * c1 + ck * s1;
    ck = next_c;
    const double a = k <= cos.size() ? cos[k - 1] : 0;
    const double b = k <= sin.size() ? sin[k - 1] : 0;
    const double kk = static_cast<double>(k);
    value += a * ck + b * sk;
    derivative += kk * (b * ck - a * sk);
    second -= kk * kk * (a * ck + b * sk);
  }
}

double WrapAngle(double theta) {
  double w = std::fmod(theta, kTwoPi);
  if (w < 0) w += kTwoPi;
  return w >= kTwoPi ? 0 : w;
}

double AngleDifference(double a, double b) {
  const double d = WrapAngle(a - b + std::numbers::pi) - std::numbers::pi;
  return d;
}

Eigen::VectorXd OrthogonalToU(const Eigen::VectorXd& x) {
  return x.array() - x.mean();
}

MarkerShape::MarkerShape(std::string name, std::vector<ShapePiece> pieces)
    : name_(std::move(name)), pieces_(std::move(pieces)) {
  if (pieces_.empty()) throw std::invalid_argument("marker shape " + name_ + ": no pieces");
  ridges_ = static_cast<int>(pieces_.front().ridges.size());
  if (ridges_ < 2 || ridges_ > kMaxMarkerRidges) {
    throw std::invalid_argument("marker shape " + name_ + ": needs 2 .. " + std::to_string(kMaxMarkerRidges) +
                                " ridges (eq. 2 has two unknowns, theta and t)");
  }
  double expected_begin = 0;
  for (const ShapePiece& p : pieces_) {
    if (static_cast<int>(p.ridges.size()) != ridges_) {
      throw std::invalid_argument("marker shape " + name_ + ": pieces differ in their number of ridges");
    }
    if (p.begin != expected_begin || !(p.end > p.begin)) {
      throw std::invalid_argument("marker shape " + name_ +
                                  ": pieces must cover [0, 2 pi) in increasing order without gaps");
    }
    expected_begin = p.end;
  }
  if (expected_begin != kTwoPi) {
    throw std::invalid_argument("marker shape " + name_ + ": the last piece must end at 2 pi");
  }
}

MarkerShape MarkerShape::FromFourier(std::string name, std::vector<RidgeCurve> ridges) {
  return MarkerShape(std::move(name), {ShapePiece{0, kTwoPi, std::move(ridges)}});
}

MarkerShape MarkerShape::FromProjectedPath(std::string name, const std::vector<PathSegment>& segments) {
  if (segments.empty()) throw std::invalid_argument("marker path " + name + ": no segments");
  const Eigen::Index n = segments.front().from.size();
  std::vector<double> length;
  double total = 0;
  for (const PathSegment& s : segments) {
    if (s.from.size() != n || s.to.size() != n) {
      throw std::invalid_argument("marker path " + name + ": segments differ in their number of ridges");
    }
    length.push_back((OrthogonalToU(s.to) - OrthogonalToU(s.from)).norm());
    if (!(length.back() > 0)) {
      throw std::invalid_argument("marker path " + name +
                                  ": a segment has no length orthogonal to u (its ridges only translate)");
    }
    total += length.back();
  }
  std::vector<ShapePiece> pieces;
  double travelled = 0;
  for (std::size_t k = 0; k < segments.size(); ++k) {
    const Eigen::VectorXd a = OrthogonalToU(segments[k].from), b = OrthogonalToU(segments[k].to);
    // Eq. (34) per segment: the lift that puts the segment's lowest ridge at
    // 0. Along a straight segment each component is linear, so its minimum
    // is at an end.
    const double lift = -std::min(a.minCoeff(), b.minCoeff());
    ShapePiece piece;
    piece.begin = kTwoPi * travelled / total;
    travelled += length[k];
    piece.end = k + 1 == segments.size() ? kTwoPi : kTwoPi * travelled / total;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double slope = (b[i] - a[i]) / (piece.end - piece.begin);
      piece.ridges.push_back(RidgeCurve{{a[i] + lift - slope * piece.begin, slope}, {}, {}});
    }
    pieces.push_back(std::move(piece));
  }
  return MarkerShape(std::move(name), std::move(pieces));
}

int MarkerShape::PieceIndex(double theta) const {
  const double w = WrapAngle(theta);
  const auto it = std::upper_bound(pieces_.begin(), pieces_.end(), w,
                                   [](double v, const ShapePiece& p) { return v < p.end; });
  return it == pieces_.end() ? static_cast<int>(pieces_.size()) - 1
                             : static_cast<int>(it - pieces_.begin());
}

Eigen::VectorXd MarkerShape::PieceValue(int piece, double theta) const {
  return EvalPiece(pieces_[static_cast<std::size_t>(piece)], theta, &RidgeCurve::Value);
}
Eigen::VectorXd MarkerShape::PieceDerivative(int piece, double theta) const {
  return EvalPiece(pieces_[static_cast<std::size_t>(piece)], theta, &RidgeCurve::Derivative);
}
Eigen::VectorXd MarkerShape::PieceSecondDerivative(int piece, double theta) const {
  return EvalPiece(pieces_[static_cast<std::size_t>(piece)], theta, &RidgeCurve::SecondDerivative);
}

void MarkerShape::PieceJet(int piece, double theta, RidgeVector& f, RidgeVector& df, RidgeVector& d2f) const {
  const ShapePiece& p = pieces_[static_cast<std::size_t>(piece)];
  f.resize(ridges_);
  df.resize(ridges_);
  d2f.resize(ridges_);
  for (int i = 0; i < ridges_; ++i) p.ridges[static_cast<std::size_t>(i)].Jet(theta, f[i], df[i], d2f[i]);
}

Eigen::VectorXd MarkerShape::Value(double theta) const {
  const double w = WrapAngle(theta);
  return PieceValue(PieceIndex(w), w);
}
Eigen::VectorXd MarkerShape::Derivative(double theta) const {
  const double w = WrapAngle(theta);
  return PieceDerivative(PieceIndex(w), w);
}
Eigen::VectorXd MarkerShape::SecondDerivative(double theta) const {
  const double w = WrapAngle(theta);
  return PieceSecondDerivative(PieceIndex(w), w);
}

Eigen::VectorXd MarkerShape::LimitFromBelow(double theta) const {
  const double w = WrapAngle(theta);
  if (w == 0) return PieceValue(static_cast<int>(pieces_.size()) - 1, kTwoPi);
  const int k = PieceIndex(w);
  // At a piece's begin the limit from below is the previous piece's end.
  if (w == pieces_[static_cast<std::size_t>(k)].begin) return PieceValue(k - 1, w);
  return PieceValue(k, w);
}

std::vector<double> MarkerShape::Discontinuities() const {
  std::vector<double> jumps;
  const int last = static_cast<int>(pieces_.size()) - 1;
  // The wrap: the end of the last piece against the start of the first.
  if ((PieceValue(last, kTwoPi) - PieceValue(0, 0)).lpNorm<Eigen::Infinity>() > kJumpTolerance) {
    jumps.push_back(0);
  }
  for (int k = 1; k <= last; ++k) {
    const double at = pieces_[static_cast<std::size_t>(k)].begin;
    if ((PieceValue(k - 1, at) - PieceValue(k, at)).lpNorm<Eigen::Infinity>() > kJumpTolerance) {
      jumps.push_back(at);
    }
  }
  return jumps;
}

// ---------------------------------------------------------------------------
// Fixture reader.

namespace {

std::vector<double> ReadNumbers(const JsonNode& node, std::size_t max_size, const std::string& what) {
  const std::size_t size = node.ArraySize();
  if (size > max_size) node.FailExpected("at most " + std::to_string(max_size) + " " + what);
  std::vector<double> v;
  for (std::size_t i = 0; i < size; ++i) v.push_back(node.At(i).NumberIn(-1e3, 1e3, "a length in mm"));
  return v;
}

Eigen::VectorXd ReadPoint(const JsonNode& node, int ridges) {
  node.ArraySize(static_cast<std::size_t>(ridges));
  Eigen::VectorXd p(ridges);
  for (int i = 0; i < ridges; ++i) {
    p[i] = node.At(static_cast<std::size_t>(i)).NumberIn(-1e3, 1e3, "a ridge position in mm");
  }
  return p;
}

RidgeCurve ReadRidge(const JsonNode& node) {
  CheckMembers(node, {"poly", "cos", "sin"});
  RidgeCurve c;
  if (auto p = node.Find("poly")) c.poly = ReadNumbers(*p, kMaxPolyTerms, "polynomial coefficients");
  if (auto p = node.Find("cos")) c.cos = ReadNumbers(*p, kMaxHarmonics, "harmonics");
  if (auto p = node.Find("sin")) c.sin = ReadNumbers(*p, kMaxHarmonics, "harmonics");
  if (c.poly.empty() && c.cos.empty() && c.sin.empty()) node.FailExpected("at least one of poly, cos, sin");
  return c;
}

std::vector<ShapePiece> ReadPieces(const JsonNode& node, int ridges) {
  const std::size_t count = node.ArraySize();
  if (count == 0) node.FailExpected("at least one piece");
  std::vector<ShapePiece> pieces;
  double expected_begin = 0;
  for (std::size_t k = 0; k < count; ++k) {
    const JsonNode p = node.At(k);
    CheckMembers(p, {"begin", "end", "ridges"});
    ShapePiece piece;
    piece.begin = p.At("begin").NumberIn(0, kTwoPi, "an angle in radians, 0 .. 2 pi");
    if (std::abs(piece.begin - expected_begin) > kTurnTolerance) {
      p.At("begin").FailExpected("the end of the previous piece (" + std::to_string(expected_begin) +
                                 "): pieces cover [0, 2 pi) in order without gaps");
    }
    piece.begin = expected_begin;
    piece.end = p.At("end").NumberIn(0, kTwoPi + kTurnTolerance, "an angle in radians, 0 .. 2 pi");
    if (std::abs(piece.end - kTwoPi) <= kTurnTolerance) piece.end = kTwoPi;
    if (!(piece.end > piece.begin)) p.At("end").FailExpected("an angle greater than begin");
    if (k + 1 == count && piece.end != kTwoPi) {
      p.At("end").FailExpected("2 pi (6.283185307179586): the last piece closes the turn");
    }
    const JsonNode r = p.At("ridges");
    r.ArraySize(static_cast<std::size_t>(ridges));
    for (int i = 0; i < ridges; ++i) piece.ridges.push_back(ReadRidge(r.At(static_cast<std::size_t>(i))));
    expected_begin = piece.end;
    pieces.push_back(std::move(piece));
  }
  return pieces;
}

std::vector<PathSegment> ReadPath(const JsonNode& node, int ridges) {
  const std::size_t count = node.ArraySize();
  if (count == 0) node.FailExpected("at least one segment");
  std::vector<PathSegment> segments;
  for (std::size_t k = 0; k < count; ++k) {
    const JsonNode s = node.At(k);
    CheckMembers(s, {"from", "to"});
    PathSegment seg{ReadPoint(s.At("from"), ridges), ReadPoint(s.At("to"), ridges)};
    if ((OrthogonalToU(seg.to) - OrthogonalToU(seg.from)).norm() <= 1e-9) {
      s.FailExpected("a segment with length orthogonal to u = (1, ..., 1) (from and to differ by more "
                     "than a translation along the shaft)");
    }
    segments.push_back(std::move(seg));
  }
  return segments;
}

}  // namespace

MarkerShape MarkerShapeFromJson(const JsonNode& root) {
  CheckMembers(root, {"id", "kind", "units", "description", "notes", "source", "ridges", "pieces", "path"});
  if (root.At("kind").String() != "marker-shape") root.At("kind").FailExpected("\"marker-shape\"");
  const JsonNode units = root.At("units");
  CheckMembers(units, {"length", "angle"});
  if (units.At("length").String() != "mm") units.At("length").FailExpected("\"mm\"");
  if (units.At("angle").String() != "rad") units.At("angle").FailExpected("\"rad\"");
  const std::string id = root.At("id").NonEmptyString();
  root.At("description").NonEmptyString();
  if (auto n = root.Find("notes")) n->String();
  if (auto s = root.Find("source")) s->String();
  const int ridges = root.At("ridges").IntIn(2, kMaxMarkerRidges, "a number of ridges");
  const auto pieces = root.Find("pieces");
  const auto path = root.Find("path");
  if (pieces.has_value() == path.has_value()) {
    root.Fail("expected exactly one of \"pieces\" (f per piece) and \"path\" (straight segments, eq. 34)");
  }
  if (pieces) return MarkerShape(id, ReadPieces(*pieces, ridges));
  return MarkerShape::FromProjectedPath(id, ReadPath(*path, ridges));
}

RidgeCurve RidgeCurveFromJson(const JsonNode& node) { return ReadRidge(node); }

nlohmann::json RidgeCurveToJson(const RidgeCurve& curve) {
  nlohmann::json out = nlohmann::json::object();
  if (!curve.poly.empty()) out["poly"] = curve.poly;
  if (!curve.cos.empty()) out["cos"] = curve.cos;
  if (!curve.sin.empty()) out["sin"] = curve.sin;
  return out;
}

nlohmann::json MarkerShapeToJson(const MarkerShape& shape, const std::string& description) {
  nlohmann::json pieces = nlohmann::json::array();
  for (const ShapePiece& p : shape.pieces()) {
    nlohmann::json ridges = nlohmann::json::array();
    for (const RidgeCurve& c : p.ridges) ridges.push_back(RidgeCurveToJson(c));
    pieces.push_back({{"begin", p.begin}, {"end", p.end}, {"ridges", std::move(ridges)}});
  }
  return {{"id", shape.name()},
          {"kind", "marker-shape"},
          {"units", {{"length", "mm"}, {"angle", "rad"}}},
          {"description", description},
          {"ridges", shape.ridges()},
          {"pieces", std::move(pieces)}};
}

MarkerShape ReadMarkerShapeFile(const std::string& path) {
  const nlohmann::json json = ReadJsonFile(path);
  return MarkerShapeFromJson(JsonNode(json, path));
}

}  // namespace calbench
