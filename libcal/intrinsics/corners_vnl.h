// mrcal's corners.vnl: pre-detected chessboard corners, one line per corner
//
//   # filename x y level
//   img01.png 123.4 56.7 0
//   img01.png - - -          (corner not detected)
//   img02.png - -            (one line: target not found in this view)
//
// The corners of a view are consecutive lines, in the target's order (row
// by row); weight = 2^-level (level: mrgingham's decimation level, an
// integer 0..kMaxCornerLevel; a fractional level is truncated as mrcal
// does); '-' or a negative level marks a missing corner, and so does a
// negative x or y (mrcal's reader). This lets detections from mrgingham or any other tool feed the
// solvers, and lets our detections feed mrcal-calibrate-cameras.
#pragma once

#include <istream>
#include <optional>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "libcal/camera/detection.h"

namespace calbench {

// A malformed corners file; what() is "<file>:<line>: <problem>", or
// "<file>: <problem>" for the file as a whole (line 0).
class CornersFileError : public std::runtime_error {
 public:
  CornersFileError(const std::string& file, int line, const std::string& detail)
      : std::runtime_error(file + (line > 0 ? ":" + std::to_string(line) : std::string()) + ": " +
                           detail),
        line_(line) {}
  int line() const { return line_; }

 private:
  int line_;
};

struct CornersVnlView {
  std::string filename;
  // nullopt: the file lists the view without a detection.
  std::optional<BoardDetection> detection;
};

// The largest decimation level accepted: 2^16 = 65536-fold decimation
// leaves less than one pixel of any imager, so a larger level is not a
// detection (and 1 << level would overflow).
inline constexpr int kMaxCornerLevel = 16;
// How far beyond the last pixel centre (W - 1, H - 1) a corner may lie:
// sub-pixel refinement can put an edge corner up to half a pixel out.
inline constexpr double kCornerImagerMarginPx = 1.0;

// Reads corners for a target of num_corners corners, in file order. imager
// is copied into each detection (the format does not carry it) and, if
// non-zero, every corner must lie on it (x <= W - 1 + kCornerImagerMarginPx,
// likewise y). source names the stream in errors. Throws CornersFileError
// for a malformed line (wrong column count, a non-numeric or non-finite
// value, a level above kMaxCornerLevel, a corner off the imager), a view
// with a corner count other than 1 or num_corners, or no view at all (an
// empty file).
std::vector<CornersVnlView> ReadCornersVnl(std::istream& in, int num_corners, ImagerSize imager,
                                           const std::string& source);
// As above from a file; throws CornersFileError (line 0) if it is a
// directory or unreadable.
std::vector<CornersVnlView> ReadCornersVnlFile(const std::string& path, int num_corners,
                                               ImagerSize imager);

// Writes views in the same format (level = -log2(weight), rounded to an
// integer as mrcal's level column is).
void WriteCornersVnl(std::ostream& out, const std::vector<CornersVnlView>& views, int num_corners);

}  // namespace calbench
