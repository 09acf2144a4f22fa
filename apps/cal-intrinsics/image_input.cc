#include "image_input.h"

#include <fmt/core.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <functional>
#include <mutex>
#include <thread>

#include "libcal/camera/detection.h"
#include "libcal/camera/image_header.h"
#include "libcal/camera/opencv_api.h"

namespace calbench {
namespace {

// What happened to one image, decided once.
struct ImageResult {
  std::optional<BoardDetection> detection;
  std::string skip_reason;  // non-empty: skipped, not a view
  std::string not_found_note;  // why the board was not found, when there is more to say
  double seconds = 0;
};

int Workers(int jobs, std::size_t tasks) {
  const int cores = std::max(1, int(std::thread::hardware_concurrency()));
  const int wanted = jobs > 0 ? jobs : cores;
  return std::max(1, std::min(wanted, int(tasks)));
}

// Runs task(i) for every i < n on `workers` threads.
void ParallelFor(std::size_t n, int workers, const std::function<void(std::size_t)>& task) {
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t i = next++; i < n; i = next++) task(i);
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();
}

// ReadImage's messages start with the path, which the progress line names.
std::string WithoutPath(const std::string& message, const std::string& path) {
  const std::string prefix = path + ": ";
  return message.starts_with(prefix) ? message.substr(prefix.size()) : message;
}

ImageU8 Read(const std::string& path, std::string* error) {
  try {
    return ReadImage(path);
  } catch (const std::exception& e) {  // ImageFileError, or anything else a decoder throws
    *error = WithoutPath(e.what(), path);
    return {};
  }
}

ImageResult DetectOne(const ImageU8& image, const CalibrationTarget& target, double budget_s) {
  ImageResult r;
  if (const auto* board = std::get_if<ChessboardSpec>(&target.spec)) {
    ChessboardDetectOptions o;
    o.budget_s = budget_s;
    ChessboardOutcome c = DetectChessboardReported(image, *board, o);
    r.seconds = c.seconds;
    if (!c.refusal.empty()) r.skip_reason = c.refusal;
    else if (c.budget_exceeded) r.not_found_note = c.Describe(o);
    r.detection = std::move(c.detection);
    return r;
  }
  // AprilGrids: libapriltag is linear in the image; the same size limits apply.
  if (const std::string refusal = ImageSearchRefusal(image); !refusal.empty()) {
    r.skip_reason = refusal;
    return r;
  }
  const auto t0 = std::chrono::steady_clock::now();
  try {
    r.detection = DetectAprilGrid(image, std::get<AprilGridSpec>(target.spec));
  } catch (const std::exception& e) {
    r.skip_reason = std::string("detection failed (") + e.what() + ")";
  }
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

ImageResult ProcessImage(const std::string& path, const CalibrationTarget& target,
                         ImagerSize imager, double budget_s) {
  ImageResult r;
  const ImageU8 image = Read(path, &r.skip_reason);
  if (!r.skip_reason.empty()) return r;
  if (image.width < kMinSearchSide || image.height < kMinSearchSide) return DetectOne(image, target, budget_s);
  if (image.width != imager.width || image.height != imager.height) {
    r.skip_reason = fmt::format("{}x{} differs from the first image's {}x{}", image.width,
                                image.height, imager.width, imager.height);
    return r;
  }
  return DetectOne(image, target, budget_s);
}

std::string ProgressText(const ImageResult& r, int num_corners) {
  if (!r.skip_reason.empty()) return "SKIPPED: " + r.skip_reason;
  if (!r.detection) {
    return fmt::format("target NOT FOUND{}, {:.2f} s",
                       r.not_found_note.empty() ? "" : " (" + r.not_found_note + ")", r.seconds);
  }
  return fmt::format("{}/{} corners, {:.2f} s", r.detection->NumValid(), num_corners, r.seconds);
}

// The first image in input order that decodes to a searchable size sets
// the imager size (a stray 1 px file first must not skip every view).
ImagerSize FirstImager(const std::vector<std::string>& paths) {
  for (const auto& path : paths) {
    std::string error;
    const ImageU8 image = Read(path, &error);
    if (error.empty() && image.width >= kMinSearchSide && image.height >= kMinSearchSide) {
      return {image.width, image.height};
    }
  }
  return {};
}

// Tries the chessboard one inner corner larger each way on up to two
// views: those where the declared board was found (a board declared too
// small is often found as a sub-board), or, if it was found in none, those
// where it was not (then nothing was found at all).
std::optional<std::pair<int, int>> LargerBoardFound(const DetectedImages& d, const ChessboardSpec& board,
                                                    int workers, double budget_s) {
  struct Trial {
    std::string path;
    ChessboardSpec larger;
    bool found = false;
  };
  const bool any_found = d.not_found.size() < d.views.size();
  std::vector<Trial> trials;
  for (const auto& v : d.views) {
    if (v.detection.has_value() != any_found) continue;
    for (const ChessboardSpec& larger : {ChessboardSpec{board.cols + 1, board.rows, board.spacing_mm},
                                         ChessboardSpec{board.cols, board.rows + 1, board.spacing_mm}}) {
      trials.push_back({v.filename, larger});
    }
    if (trials.size() >= 4) break;
  }
  ParallelFor(trials.size(), workers, [&](std::size_t i) {
    std::string error;
    const ImageU8 image = Read(trials[i].path, &error);
    ChessboardDetectOptions o;
    o.budget_s = budget_s;
    trials[i].found = error.empty() && DetectChessboard(image, trials[i].larger, o).has_value();
  });
  for (const Trial& t : trials)
    if (t.found) return std::pair{t.larger.cols, t.larger.rows};
  return std::nullopt;
}

void PrintSummary(const DetectedImages& d, std::size_t total, std::FILE* out) {
  fmt::print(out, "board found in {} of {} image(s)\n", d.views.size() - d.not_found.size(), total);
  if (!d.not_found.empty()) {
    fmt::print(out, "target NOT FOUND in {} view(s), not used:\n", d.not_found.size());
    for (const auto& p : d.not_found) fmt::print(out, "  {}\n", p);
  }
  if (!d.skipped.empty()) {
    fmt::print(out, "SKIPPED {} image(s), not inputs of this calibration:\n", d.skipped.size());
    for (const auto& s : d.skipped) fmt::print(out, "  {}: {}\n", s.path, s.reason);
  }
}

}  // namespace

void AddImageInputOptions(CLI::App& app, ImageInputOptions* options) {
  app.add_option("--jobs", options->jobs, "images detected in parallel (default: one per core)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--detection-budget", options->detection_budget_s,
                 "seconds per image after which no further chessboard locator is tried")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
}

DetectedImages DetectImages(const std::vector<std::string>& paths, const CalibrationTarget& target,
                            const ImageInputOptions& options, std::FILE* out) {
  DetectedImages d;
  d.imager = FirstImager(paths);
  const int workers = Workers(options.jobs, paths.size());
  // Our threads are the parallelism; OpenCV's own pool would oversubscribe.
  if (workers > 1) LimitOpenCvThreads(1);
  std::vector<ImageResult> results(paths.size());
  std::mutex print;
  std::size_t done = 0;
  ParallelFor(paths.size(), workers, [&](std::size_t i) {
    results[i] = ProcessImage(paths[i], target, d.imager, options.detection_budget_s);
    const std::lock_guard<std::mutex> lock(print);
    fmt::print(out, "{}/{} {}: {}\n", ++done, paths.size(), paths[i],
               ProgressText(results[i], target.NumCorners()));
    std::fflush(out);
  });
  for (std::size_t i = 0; i < paths.size(); ++i) {
    ImageResult& r = results[i];
    if (!r.skip_reason.empty()) {
      d.skipped.push_back({paths[i], r.skip_reason});
      continue;
    }
    if (!r.detection) d.not_found.push_back(paths[i]);
    d.views.push_back({paths[i], std::move(r.detection)});
    d.inputs.push_back(paths[i]);
  }
  PrintSummary(d, paths.size(), out);
  if (const auto* board = std::get_if<ChessboardSpec>(&target.spec)) {
    d.larger_board_found = LargerBoardFound(d, *board, workers, options.detection_budget_s);
    if (d.larger_board_found) {
      fmt::print(out,
                 "WARNING: a {}x{} chessboard is visible where {}x{} was declared{}: the board in the "
                 "images probably has {}x{} (or more) inner corners. A board declared too small "
                 "is found as a sub-board whose position differs from view to view, so its corners "
                 "are mislabelled; count the INNER corners and give the true size.\n",
                 d.larger_board_found->first, d.larger_board_found->second, board->cols, board->rows,
                 d.not_found.size() == d.views.size() ? " (and found in no view)" : "",
                 d.larger_board_found->first, d.larger_board_found->second);
    }
  }
  std::fflush(out);
  return d;
}

}  // namespace calbench
