// SHA-256 of files and byte strings (for provenance records).
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>

namespace calbench {

// A file could not be opened or read; what() names the path and the reason.
class FileReadError : public std::runtime_error {
 public:
  FileReadError(std::filesystem::path path, const std::string& message);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// Lower-case hex SHA-256 (64 characters) of the file's content, read in
// fixed-size chunks so that multi-gigabyte ultrasound recordings need no
// memory. Throws FileReadError for a missing, unreadable or non-regular file
// (a directory, a FIFO that would block forever).
std::string Sha256File(const std::filesystem::path& path);

// Lower-case hex SHA-256 of bytes.
std::string Sha256Hex(std::string_view bytes);

}  // namespace calbench
