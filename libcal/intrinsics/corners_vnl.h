// mrcal's corners.vnl: pre-detected chessboard corners, one line per corner
//
//   # filename x y level
//   img01.png 123.4 56.7 0
//   img01.png - - -          (corner not detected)
//   img02.png - -            (one line: target not found in this view)
//
// The corners of a view are consecutive lines, in the target's order (row
// by row); weight = 2^-level, '-' or a negative level marks a missing
// corner. This lets detections from mrgingham or any other tool feed the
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

// A malformed corners file; what() is "<file>:<line>: <problem>".
class CornersFileError : public std::runtime_error {
 public:
  CornersFileError(const std::string& file, int line, const std::string& detail)
      : std::runtime_error(file + ":" + std::to_string(line) + ": " + detail), line_(line) {}
  int line() const { return line_; }

 private:
  int line_;
};

struct CornersVnlView {
  std::string filename;
  // nullopt: the file lists the view without a detection.
  std::optional<BoardDetection> detection;
};

// Reads corners for a target of num_corners corners, in file order. imager
// is copied into each detection (the format does not carry it). source
// names the stream in errors. Throws CornersFileError for a malformed line
// (wrong column count, a non-numeric value) or a view with a corner count
// other than 1 or num_corners.
std::vector<CornersVnlView> ReadCornersVnl(std::istream& in, int num_corners, ImagerSize imager,
                                           const std::string& source);
// As above from a file; throws CornersFileError (line 0) if unreadable.
std::vector<CornersVnlView> ReadCornersVnlFile(const std::string& path, int num_corners,
                                               ImagerSize imager);

// Writes views in the same format (level = -log2(weight), rounded to an
// integer as mrcal's level column is).
void WriteCornersVnl(std::ostream& out, const std::vector<CornersVnlView>& views, int num_corners);

}  // namespace calbench
