#include "outputs.h"

#include <fmt/core.h>
#include <unistd.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <system_error>

namespace fs = std::filesystem;

namespace calbench {
namespace {

fs::path FolderOf(const fs::path& p) {
  return p.parent_path().empty() ? fs::path(".") : p.parent_path();
}

void CheckOne(const OutputPath& o, bool force) {
  const fs::path p(o.path);
  auto fail = [&](const std::string& why) {
    throw OutputPathError(o.option + " " + Printable(o.path) + ": " + why);
  };
  std::error_code ec;
  const fs::path folder = FolderOf(p);
  if (!fs::exists(folder, ec)) fail("the folder " + folder.string() + " does not exist; create it first");
  if (!fs::is_directory(folder, ec)) fail(folder.string() + " is not a folder");
  if (::access(folder.c_str(), W_OK | X_OK) != 0) fail("cannot write in the folder " + folder.string());
  const fs::file_status s = fs::symlink_status(p, ec);
  if (!fs::exists(s)) return;
  if (fs::is_directory(fs::status(p, ec))) fail("is a directory; give a file name");
  if (!force)
    fail("exists; pass --force to replace it (the old file is kept as " + Printable(p.filename().string()) +
         ".bak-<UTC time>)");
  if (!fs::is_regular_file(fs::status(p, ec))) fail("exists and is not a regular file");
}

}  // namespace

void CheckOutputPaths(const std::vector<OutputPath>& outputs, bool force) {
  std::vector<std::pair<fs::path, const OutputPath*>> seen;
  for (const OutputPath& o : outputs) {
    if (o.path.empty()) continue;
    CheckOne(o, force);
    const fs::path canonical = fs::weakly_canonical(fs::absolute(o.path));
    for (const auto& [other, by] : seen) {
      if (other == canonical) {
        throw OutputPathError(o.option + " " + Printable(o.path) + " is the same file as " +
                              by->option + " " + Printable(by->path));
      }
    }
    seen.emplace_back(canonical, &o);
  }
}

std::vector<WriteResult> CommitAll(const std::vector<RenderedOutput>& outputs,
                                   const WriteOptions& options) {
  std::vector<WriteResult> written;
  for (const RenderedOutput& o : outputs) {
    try {
      written.push_back(WriteFileAtomically(o.path, o.contents, options));
    } catch (const FileWriteError& e) {
      // Newest first, so a backup is never renamed over a file still needed.
      std::string undone;
      for (auto w = written.rbegin(); w != written.rend(); ++w) {
        std::error_code ec;
        if (w->backup) fs::rename(*w->backup, w->path, ec);
        else fs::remove(w->path, ec);
        undone += (undone.empty() ? "" : ", ") + w->path.string() + (ec ? " (FAILED: " + ec.message() + ")" : "");
      }
      throw FileWriteError(e.path(), std::string(e.what()) +
                                         (undone.empty() ? "; nothing was written"
                                                         : "; taken back so that no partial set "
                                                           "remains: " + undone));
    }
  }
  return written;
}

bool IsUtf8(const std::string& text) {
  try {
    (void)nlohmann::json(text).dump();  // the document writer's own rule
    return true;
  } catch (const nlohmann::json::type_error&) {
    return false;
  }
}

std::string Printable(const std::string& text) {
  std::string out;
  for (std::size_t i = 0; i < text.size();) {
    const auto c = static_cast<unsigned char>(text[i]);
    const std::size_t n = c < 0x80 ? 1 : (c >> 5) == 6 ? 2 : (c >> 4) == 14 ? 3 : (c >> 3) == 30 ? 4 : 0;
    bool ok = n > 0 && i + n <= text.size();
    for (std::size_t k = 1; ok && k < n; ++k) ok = (static_cast<unsigned char>(text[i + k]) >> 6) == 2;
    if (ok) {
      out.append(text, i, n);
      i += n;
    } else {
      out += fmt::format("\\x{:02x}", c);
      ++i;
    }
  }
  return out;
}

}  // namespace calbench
