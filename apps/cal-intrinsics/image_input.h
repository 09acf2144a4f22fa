// cal-intrinsics' image pipeline: reads and detects every image in
// parallel (a pool of --jobs threads, results in input order), prints one
// progress line per image as it finishes (flushed, so it appears live in a
// pipe or a log file), and decides once what happens to each image: a view
// (board found or not), or skipped with the reason. Skipped images are not
// inputs of the calibration, so they are not hashed into its provenance.
#pragma once

#include <CLI/CLI.hpp>

#include <cstdio>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "libcal/intrinsics/corners_vnl.h"
#include "libcal/intrinsics/target.h"

namespace calbench {

struct ImageInputOptions {
  int jobs = 0;                     // worker threads; 0 = one per core
  double detection_budget_s = 4.0;  // per image, see ChessboardDetectOptions::budget_s
};

// --jobs and --detection-budget.
void AddImageInputOptions(CLI::App& app, ImageInputOptions* options);

struct SkippedImage {
  std::string path;
  std::string reason;
};

struct DetectedImages {
  ImagerSize imager;                   // of the first readable image
  std::vector<CornersVnlView> views;   // read and searched, input order (detection nullopt: not found)
  std::vector<std::string> inputs;     // the files the views came from: the calibration's inputs
  std::vector<SkippedImage> skipped;   // unreadable, refused or of another size, input order
  std::vector<std::string> not_found;  // views whose board was not found, input order
  // A chessboard one corner larger in a direction (cols, rows) was found
  // in a view where the declared board was: the board in the images is
  // probably larger than declared (declaring 8x6 on a 9x6 board finds 8x6).
  std::optional<std::pair<int, int>> larger_board_found;
};

// Reads and detects paths; progress and the summary go to out.
DetectedImages DetectImages(const std::vector<std::string>& paths, const CalibrationTarget& target,
                            const ImageInputOptions& options, std::FILE* out = stdout);

}  // namespace calbench
