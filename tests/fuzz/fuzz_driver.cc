// A small stand-alone driver for libFuzzer-style fuzz targets
// (extern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t)), for
// builds without libFuzzer (GCC, the ci preset). It runs every file of the
// seed corpus, then --runs seeded random mutations of them, within
// --max-seconds:
//
//   fuzz_document [--runs N] [--seed S] [--max-seconds T] [--timeout T]
//                 [--max-len BYTES] [--crash-dir DIR] FILE_OR_DIR...
//
// Mutations are the generic ones (bit flips, byte insertion, deletion,
// duplication, splicing of two corpus files, truncation) and the ones that
// broke calbench's parsers: deep nesting (up to 100,000 levels), long
// strings (up to 50,000 characters) and numbers such as 1e309, -0, NaN,
// 9.2e18 and integers at the edges of int/int64. The same seed gives the
// same inputs, so a failure in CI reproduces exactly.
//
// A crash (signal, sanitizer report), a hang (one input running longer than
// --timeout) or an abort from the target writes the input to
// DIR/crash-<target>-<run> (under the sanitizers the file is there while the
// input runs) and fails; run the binary on that file alone to
// reproduce. Exits 0 when every input passed.
#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#if defined(__SANITIZE_ADDRESS__) || defined(CALBENCH_FUZZ_SANITIZED)
#include <sanitizer/common_interface_defs.h>
#define CALBENCH_FUZZ_USE_SANITIZER_DEATH_CALLBACK 1
#endif

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

namespace fs = std::filesystem;

struct Options {
  long long runs = 0;
  std::uint64_t seed = 1;
  double max_seconds = 10;
  unsigned timeout_seconds = 10;
  std::size_t max_len = 1 << 20;
  fs::path crash_dir = ".";
  std::vector<fs::path> inputs;
};

// ---- Saving the input that failed ----------------------------------------------
// Set before each input, read by the signal handlers: plain globals, written
// with async-signal-safe calls only.

const std::string* g_current = nullptr;
char g_crash_path[4096] = {};
const char* g_what = "";

void WriteAll(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n <= 0) return;
    data += n;
    size -= std::size_t(n);
  }
}

void WriteMessage(const char* text) { WriteAll(2, text, std::strlen(text)); }

bool SaveCurrentInputQuietly() {
  if (!g_current || !g_crash_path[0]) return false;
  const int fd = ::open(g_crash_path, O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  WriteAll(fd, g_current->data(), g_current->size());
  ::close(fd);
  return true;
}

void SaveCurrentInput() {
  if (!SaveCurrentInputQuietly()) return;
  WriteMessage("fuzz_driver: ");
  WriteMessage(g_what);
  WriteMessage(": the input is saved as ");
  WriteMessage(g_crash_path);
  WriteMessage("\n");
}

void OnFatalSignal(int sig) {
  g_what = sig == SIGALRM ? "input timed out (a hang)" : "crash";
  SaveCurrentInput();
  ::signal(sig == SIGALRM ? SIGABRT : sig, SIG_DFL);
  ::raise(sig == SIGALRM ? SIGABRT : sig);
}

void InstallHandlers() {
  // The handlers must run on their own stack: a stack overflow is one of
  // the crashes we look for.
  static std::array<char, 1 << 16> alt_stack;
  stack_t ss = {};
  ss.ss_sp = alt_stack.data();
  ss.ss_size = alt_stack.size();
  ::sigaltstack(&ss, nullptr);
  struct sigaction sa = {};
  sa.sa_handler = OnFatalSignal;
  sa.sa_flags = SA_ONSTACK | SA_RESETHAND;
  sigemptyset(&sa.sa_mask);
#ifdef CALBENCH_FUZZ_USE_SANITIZER_DEATH_CALLBACK
  // The sanitizers report SEGV themselves (with a stack); they call back
  // here before exiting.
  __sanitizer_set_death_callback([] {
    g_what = "sanitizer report";
    SaveCurrentInput();
  });
  for (int sig : {SIGABRT, SIGALRM}) ::sigaction(sig, &sa, nullptr);
#else
  for (int sig : {SIGSEGV, SIGBUS, SIGILL, SIGFPE, SIGABRT, SIGALRM}) ::sigaction(sig, &sa, nullptr);
#endif
}

// ---- Corpus ---------------------------------------------------------------------

std::string ReadFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::pair<fs::path, std::string>> LoadCorpus(const std::vector<fs::path>& inputs) {
  std::vector<std::pair<fs::path, std::string>> corpus;
  for (const fs::path& input : inputs) {
    std::vector<fs::path> files;
    if (fs::is_directory(input)) {
      for (const auto& entry : fs::directory_iterator(input)) {
        if (entry.is_regular_file()) files.push_back(entry.path());
      }
      std::sort(files.begin(), files.end());  // the same order everywhere
    } else {
      files.push_back(input);
    }
    for (const fs::path& file : files) corpus.emplace_back(file, ReadFile(file));
  }
  return corpus;
}

// ---- Mutations ------------------------------------------------------------------

class Mutator {
 public:
  Mutator(std::uint64_t seed, const std::vector<std::pair<fs::path, std::string>>& corpus, std::size_t max_len)
      : rng_(seed), corpus_(corpus), max_len_(max_len) {}

  std::string Next() {
    std::string s = corpus_[Below(corpus_.size())].second;
    const int count = 1 + int(Below(4));
    for (int i = 0; i < count; ++i) Mutate(&s);
    if (s.size() > max_len_) s.resize(max_len_);
    return s;
  }

 private:
  std::size_t Below(std::size_t n) { return n == 0 ? 0 : std::size_t(rng_() % n); }
  std::size_t Position(const std::string& s) { return Below(s.size() + 1); }
  template <typename T, std::size_t N>
  const T& Pick(const std::array<T, N>& items) { return items[Below(N)]; }

  // A position just after a '"' (inside a string or key), or anywhere.
  std::size_t InsideAString(const std::string& s) {
    for (int tries = 0; tries < 8; ++tries) {
      const std::size_t p = s.find('"', Below(s.size()));
      if (p != std::string::npos) return p + 1;
    }
    return Position(s);
  }

  // The extent [begin, end) of a number near a random position, if any.
  bool FindNumber(const std::string& s, std::size_t* begin, std::size_t* end) {
    const auto is_num = [](char c) { return (c >= '0' && c <= '9') || c == '-' || c == '+' || c == '.' || c == 'e' || c == 'E'; };
    std::size_t p = Below(s.size());
    while (p < s.size() && !(s[p] >= '0' && s[p] <= '9')) ++p;
    if (p >= s.size()) return false;
    *begin = p;
    while (*begin > 0 && is_num(s[*begin - 1])) --*begin;
    *end = p;
    while (*end < s.size() && is_num(s[*end])) ++*end;
    return true;
  }

  void Mutate(std::string* s) {
    static constexpr std::array<char, 20> kBytes = {'"', '{', '}', '[', ']', ',', ':', '\\', '\0', '\xff',
                                                    '-', '.', 'e', '0', '9', '\n', ' ', '#', '\t', '\xc3'};
    static constexpr std::array<std::string_view, 26> kNumbers = {
        "1e309", "-1e309", "-0", "0", "NaN", "nan", "Infinity", "-inf", "9.2e18", "-1", "1e-320",
        "2147483647", "2147483648", "-2147483649", "4294967296", "18446744073709551616",
        "9223372036854775807", "-9223372036854775808", "1e18", "0.0", "31", "65535", "1e308",
        "100000", "1.7976931348623157e308", "-"};
    static constexpr std::array<std::size_t, 4> kDepths = {65, 1000, 20000, 100000};
    static constexpr std::array<std::size_t, 4> kLengths = {257, 4097, 10000, 50000};
    switch (Below(12)) {
      case 0:  // flip a bit
        if (!s->empty()) (*s)[Below(s->size())] ^= char(1 << Below(8));
        break;
      case 1:  // set an interesting byte
        if (!s->empty()) (*s)[Below(s->size())] = Pick(kBytes);
        break;
      case 2: {  // insert a few bytes
        std::string bytes;
        for (std::size_t i = 0, n = 1 + Below(8); i < n; ++i) bytes += Below(2) ? Pick(kBytes) : char(rng_());
        s->insert(Position(*s), bytes);
        break;
      }
      case 3:  // delete a range
        if (!s->empty()) {
          const std::size_t p = Below(s->size());
          s->erase(p, 1 + Below(32));
        }
        break;
      case 4:  // duplicate a range elsewhere
        if (!s->empty()) {
          const std::size_t p = Below(s->size());
          const std::string chunk = s->substr(p, 1 + Below(64));
          s->insert(Position(*s), chunk);
        }
        break;
      case 5: {  // splice: a prefix of this input, a suffix of another
        const std::string& other = corpus_[Below(corpus_.size())].second;
        *s = s->substr(0, Position(*s)) + other.substr(Below(other.size() + 1));
        break;
      }
      case 6:  // truncate
        s->resize(Position(*s));
        break;
      case 7:
      case 8: {  // replace a number by an interesting one
        std::size_t b = 0, e = 0;
        if (FindNumber(*s, &b, &e)) s->replace(b, e - b, Pick(kNumbers));
        else s->insert(Position(*s), Pick(kNumbers));
        break;
      }
      case 9: {  // deep nesting, closed or not
        const std::size_t depth = Pick(kDepths);
        const bool objects = Below(2);
        std::string open;
        open.reserve(depth * 5);
        for (std::size_t i = 0; i < depth; ++i) open += objects ? "{\"a\":" : "[";
        const std::string close = Below(2) ? std::string(depth, objects ? '}' : ']') : "";
        s->insert(Position(*s), open + (objects ? "1" : "") + close);
        break;
      }
      case 10:  // a long run of characters inside a string
        s->insert(InsideAString(*s), std::string(Pick(kLengths), Below(2) ? 'a' : '0'));
        break;
      default: {  // duplicate a line (line-based formats: corners.vnl, run logs)
        const std::size_t p = s->rfind('\n', Below(s->size() + 1));
        const std::size_t begin = p == std::string::npos ? 0 : p + 1;
        const std::size_t end = s->find('\n', begin);
        const std::string line = s->substr(begin, end == std::string::npos ? std::string::npos : end - begin + 1);
        s->insert(begin, line);
        break;
      }
    }
  }

  std::mt19937_64 rng_;
  const std::vector<std::pair<fs::path, std::string>>& corpus_;
  std::size_t max_len_;
};

// ---- Main -----------------------------------------------------------------------

[[noreturn]] void Usage(const char* argv0, const std::string& problem) {
  std::fprintf(stderr,
               "%s: %s\nusage: %s [--runs N] [--seed S] [--max-seconds T] [--timeout T] "
               "[--max-len BYTES] [--crash-dir DIR] FILE_OR_DIR...\n",
               argv0, problem.c_str(), argv0);
  std::exit(2);
}

Options ParseOptions(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= argc) Usage(argv[0], arg + " needs a value");
      return argv[++i];
    };
    try {
      if (arg == "--runs") {
        o.runs = std::stoll(value());
      } else if (arg == "--seed") {
        o.seed = std::stoull(value());
      } else if (arg == "--max-seconds") {
        o.max_seconds = std::stod(value());
      } else if (arg == "--timeout") {
        o.timeout_seconds = unsigned(std::stoul(value()));
      } else if (arg == "--max-len") {
        o.max_len = std::stoull(value());
      } else if (arg == "--crash-dir") {
        o.crash_dir = value();
      } else if (arg.starts_with("--")) {
        Usage(argv[0], "unknown option " + arg);
      } else {
        o.inputs.emplace_back(arg);
      }
    } catch (const std::logic_error&) {
      Usage(argv[0], "bad value for " + arg);
    }
  }
  if (o.inputs.empty()) Usage(argv[0], "no corpus given");
  for (const fs::path& input : o.inputs) {
    if (!fs::exists(input)) Usage(argv[0], input.string() + " does not exist");
  }
  return o;
}

void RunOne(const std::string& input, const std::string& crash_path) {
  std::snprintf(g_crash_path, sizeof g_crash_path, "%s", crash_path.c_str());
  g_current = &input;
#ifdef CALBENCH_FUZZ_USE_SANITIZER_DEATH_CALLBACK
  // UBSan's halt_on_error exits without the death callback: keep the input
  // on disk while it runs (removed, not truncated, for ext4's sake).
  ::unlink(g_crash_path);
  SaveCurrentInputQuietly();
#endif
  LLVMFuzzerTestOneInput(reinterpret_cast<const std::uint8_t*>(input.data()), input.size());
  g_current = nullptr;
#ifdef CALBENCH_FUZZ_USE_SANITIZER_DEATH_CALLBACK
  ::unlink(g_crash_path);
#endif
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = ParseOptions(argc, argv);
  const auto corpus = LoadCorpus(o.inputs);
  if (corpus.empty()) Usage(argv[0], "the corpus is empty");
  const std::string name = fs::path(argv[0]).filename().string();
  fs::create_directories(o.crash_dir);
  const auto crash_path = [&](const std::string& run) { return (o.crash_dir / ("crash-" + name + "-" + run)).string(); };
  InstallHandlers();

  const auto start = std::chrono::steady_clock::now();
  for (const auto& [path, text] : corpus) {
    ::alarm(o.timeout_seconds);
    RunOne(text, crash_path(path.filename().string()));
    ::alarm(0);
  }
  Mutator mutator(o.seed, corpus, o.max_len);
  long long done = 0;
  for (; done < o.runs; ++done) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (elapsed > o.max_seconds) break;
    const std::string input = mutator.Next();
    ::alarm(o.timeout_seconds);
    RunOne(input, crash_path(std::to_string(done)));
    ::alarm(0);
  }
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%s: %zu corpus files and %lld of %lld mutations (seed %llu) in %.1f s: no crash, no hang\n",
              name.c_str(), corpus.size(), done, o.runs, static_cast<unsigned long long>(o.seed), elapsed);
  std::fflush(stdout);
  return 0;
}
