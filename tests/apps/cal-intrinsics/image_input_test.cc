// cal-intrinsics' image pipeline (apps/cal-intrinsics/image_input.cc): the
// hard 1920 x 1080 set plus hostile files is decided view by view, skipped
// files are named and kept out of the inputs, --jobs does not change a
// detection, a board declared too small is noticed, and progress lines are
// flushed as each image finishes, also into a pipe.
#include "image_input.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>

#include "libcal/camera/opencv_api.h"
#include "tests/apps/cal-intrinsics/run_app.h"
#include "tests/libcal/camera/hard_views.h"

namespace calbench {
namespace {

namespace fs = std::filesystem;

fs::path Fresh(const std::string& name) { return apptest::FreshDir("image_input_test", name); }

// A 64 x 64 PNG whose IHDR claims 20000 x 20000 (CRC left as it was).
void WriteBomb(const fs::path& p) {
  WriteImage(p.string(), ImageU8(64, 64, 90));
  std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(16);
  const unsigned char size[8] = {0, 0, 0x4E, 0x20, 0, 0, 0x4E, 0x20};
  f.write(reinterpret_cast<const char*>(size), 8);
}

// The hostile files of the issue's mutation campaign, named for what they are.
std::vector<std::string> WriteHostileFiles(const fs::path& d) {
  WriteBomb(d / "bomb.png");
  WriteImage((d / "dot.png").string(), ImageU8(1, 1, 0));
  WriteImage((d / "strip.png").string(), ImageU8(65535, 1, 128));
  std::ofstream(d / "broken.png") << "not an image";
  fs::create_directories(d / "folder.png");
  return {(d / "bomb.png").string(), (d / "dot.png").string(), (d / "strip.png").string(),
          (d / "broken.png").string(), (d / "folder.png").string()};
}

struct HardSet {
  fs::path dir;
  std::vector<std::string> views;    // the rendered 1920 x 1080 views
  std::vector<std::string> hostile;  // WriteHostileFiles
};

const HardSet& Set() {
  static const HardSet set = [] {
    HardSet s{Fresh("hard"), {}, {}};
    s.hostile = WriteHostileFiles(s.dir);
    for (const auto& v : hardviews::Render()) {
      s.views.push_back((s.dir / v.view.name).string());
      WriteImage(s.views.back(), v.image);
    }
    WriteImage((s.dir / "other-size.png").string(), ImageU8(640, 480, 128));
    return s;
  }();
  return set;
}

// Hostile files first: the imager size must still come from the first
// usable image.
std::vector<std::string> AllPaths() {
  std::vector<std::string> p = Set().hostile;
  p.insert(p.end(), Set().views.begin(), Set().views.end());
  p.push_back((Set().dir / "other-size.png").string());
  return p;
}

std::string Detect(const std::vector<std::string>& paths, const CalibrationTarget& target, int jobs,
                DetectedImages* out) {
  std::FILE* log = std::tmpfile();
  ImageInputOptions o;
  o.jobs = jobs;
  *out = DetectImages(paths, target, o, log);
  std::rewind(log);
  std::string text;
  for (int c; (c = std::fgetc(log)) != EOF;) text += char(c);
  std::fclose(log);
  return text;
}

const SkippedImage* FindSkipped(const DetectedImages& d, const std::string& name) {
  for (const auto& s : d.skipped)
    if (fs::path(s.path).filename() == name) return &s;
  return nullptr;
}

bool Contains(const std::vector<std::string>& v, const std::string& name) {
  return std::any_of(v.begin(), v.end(), [&](const std::string& p) { return fs::path(p).filename() == name; });
}

TEST(ImageInput, HardSetAndHostileFilesAreDecidedOnceAndNamed) {
  const std::vector<std::string> paths = AllPaths();
  DetectedImages two;
  const std::string log = Detect(paths, MakeTarget(hardviews::kSpec), 2, &two);
  std::printf("%s", log.c_str());

  EXPECT_EQ(two.imager.width, 1920);
  for (const auto& [name, reason] : std::vector<std::pair<std::string, std::string>>{
           {"bomb.png", "20000 x 20000"}, {"dot.png", "too small"}, {"strip.png", "65535 x 1"},
           {"broken.png", "cannot be read"}, {"folder.png", "cannot be read"},
           {"other-size.png", "differs from the first image's 1920x1080"}}) {
    const SkippedImage* s = FindSkipped(two, name);
    ASSERT_TRUE(s) << name;
    EXPECT_NE(s->reason.find(reason), std::string::npos) << name << ": " << s->reason;
    EXPECT_NE(log.find(name + ": SKIPPED: "), std::string::npos) << name;
    EXPECT_FALSE(Contains(two.inputs, name)) << name << " is not an input";
  }
  for (const char* name : {"absent.png", "partial.png"}) {
    EXPECT_TRUE(Contains(two.not_found, name)) << name;
    EXPECT_NE(log.find(std::string(name) + ": target NOT FOUND"), std::string::npos) << name;
    EXPECT_TRUE(Contains(two.inputs, name)) << name << " was read: an input";
  }
  EXPECT_EQ(two.views.size(), Set().views.size());
  EXPECT_NE(log.find("typical-00.png: 70/70 corners, "), std::string::npos);
  EXPECT_NE(log.find("SKIPPED 6 image(s)"), std::string::npos) << log;
  EXPECT_FALSE(two.larger_board_found);

  // One progress line per image, counted 1..N in the order they finished.
  const std::regex line(R"(^(\d+)/(\d+) (\S+): (.*)$)");
  std::istringstream lines(log);
  int count = 0;
  for (std::string l; std::getline(lines, l);) {
    std::smatch m;
    if (!std::regex_match(l, m, line)) continue;
    EXPECT_EQ(std::stoi(m[1]), ++count) << l;
    EXPECT_EQ(std::stoul(m[2]), paths.size()) << l;
  }
  EXPECT_EQ(count, int(paths.size()));
}

// --jobs 1 and --jobs 2 on the same files (some hostile, the rest 640 x 480
// photographs): the same decisions, in input order, and the same corners.
TEST(ImageInput, JobsDoNotChangeDetections) {
  const fs::path d = Fresh("jobs");
  std::vector<std::string> paths = WriteHostileFiles(d);
  for (const char* name : {"right01.jpg", "right02.jpg", "right03.jpg", "right04.jpg"}) {
    paths.push_back(std::string(CALBENCH_REAL_DATA_DIR "/opencv-stereo-right/") + name);
  }
  DetectedImages one, two;
  Detect(paths, MakeTarget(ChessboardSpec{9, 6, 25}), 1, &one);
  Detect(paths, MakeTarget(ChessboardSpec{9, 6, 25}), 2, &two);
  ASSERT_EQ(two.views.size(), 4u);
  ASSERT_EQ(one.views.size(), two.views.size());
  for (std::size_t i = 0; i < one.views.size(); ++i) {
    EXPECT_EQ(one.views[i].filename, paths[5 + i]);
    EXPECT_EQ(one.views[i].filename, two.views[i].filename);
    ASSERT_EQ(one.views[i].detection.has_value(), two.views[i].detection.has_value()) << one.views[i].filename;
    if (one.views[i].detection) {
      EXPECT_EQ(one.views[i].detection->pixels, two.views[i].detection->pixels);
    }
  }
  EXPECT_EQ(one.inputs, two.inputs);
  EXPECT_EQ(one.not_found, two.not_found);
  ASSERT_EQ(one.skipped.size(), two.skipped.size());
  for (std::size_t i = 0; i < one.skipped.size(); ++i) EXPECT_EQ(one.skipped[i].path, two.skipped[i].path);
}

// The issue's case: 8x6 declared on the 9x6 board of real photographs
// finds 48/48 corners in every view; the 9x6 board is then noticed.
TEST(ImageInput, BoardDeclaredTooSmallIsNoticed) {
  std::vector<std::string> paths;
  for (const char* name : {"right01.jpg", "right02.jpg", "right03.jpg"}) {
    paths.push_back(std::string(CALBENCH_REAL_DATA_DIR "/opencv-stereo-right/") + name);
  }
  DetectedImages d;
  const std::string log = Detect(paths, MakeTarget(ChessboardSpec{8, 6, 25}), 0, &d);
  ASSERT_TRUE(d.larger_board_found) << log;
  EXPECT_EQ(*d.larger_board_found, std::make_pair(9, 6));
  EXPECT_NE(log.find("WARNING: a 9x6 chessboard is visible where 8x6 was declared"), std::string::npos) << log;
  // Declared right, nothing is said.
  DetectedImages right;
  Detect(paths, MakeTarget(ChessboardSpec{9, 6, 25}), 0, &right);
  EXPECT_FALSE(right.larger_board_found);
}

// As a process, its output into a pipe (2>&1 | cat): progress lines are
// flushed as each image finishes, so they come before the error the run
// ends with; buffered, they came after it (at exit) or were lost on
// Ctrl-C. The hostile files are skipped by name and the run still fails
// for its own reason (too few views), not at hashing a skipped file.
TEST(ImageInput, AppProgressIsFlushedIntoAPipeAndSkippedFilesAreNamed) {
  const fs::path d = Fresh("pipe");
  std::string images;
  for (const auto& p : WriteHostileFiles(d)) images += " '" + p + "'";
  WriteImage((d / "blank.png").string(), ImageU8(640, 480, 200));
  images += " " + (d / "blank.png").string() + " " CALBENCH_REAL_DATA_DIR "/opencv-stereo-right/right01.jpg";
  const fs::path log = d / "log.txt";
  // A budget too small for the later locators: SB (always run) still finds
  // the board in right01.jpg, the blank image says why it stopped.
  const std::string cmd = apptest::kCalIntrinsicsApp +
                          " --target chessboard-9x6-25mm --jobs 2 --detection-budget 0.0001 --images" +
                          images + " -o " + (d / "cam.json").string() + " 2>&1 | cat > " + log.string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::ifstream in(log);
  std::stringstream s;
  s << in.rdbuf();
  const std::string out = s.str();
  const std::size_t error = out.find("cal-intrinsics: error");
  ASSERT_NE(error, std::string::npos) << out;
  // (folder.png is a folder: --images lists the images inside it, none.)
  for (const char* name : {"bomb.png", "dot.png", "strip.png", "broken.png"}) {
    const std::size_t at = out.find(std::string(name) + ": SKIPPED: ");
    EXPECT_LT(at, error) << name << "\n" << out;
  }
  EXPECT_LT(out.find("right01.jpg: 54/54 corners"), error) << out;
  EXPECT_LT(out.find("blank.png: target NOT FOUND (detection budget of 0.0001 s exceeded"), error) << out;
  EXPECT_EQ(out.find("hash"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(d / "cam.json"));
}

}  // namespace
}  // namespace calbench
