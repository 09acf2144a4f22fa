#include "libcal/io/utc_time.h"

#include <ctime>
#include <stdexcept>

namespace calbench {
namespace {

std::string Format(std::chrono::system_clock::time_point t, const char* format) {
  // floor, not time_t conversion of a rounded value, to truncate toward the
  // past also for times before 1970.
  const auto seconds = std::chrono::floor<std::chrono::seconds>(t);
  const std::time_t tt = std::chrono::system_clock::to_time_t(seconds);
  std::tm tm{};
  if (gmtime_r(&tt, &tm) == nullptr) throw std::runtime_error("time out of range for gmtime");
  char buffer[64];
  const std::size_t n = std::strftime(buffer, sizeof(buffer), format, &tm);
  if (n == 0) throw std::runtime_error("cannot format UTC time");
  return std::string(buffer, n);
}

}  // namespace

std::string FormatUtcIso8601(std::chrono::system_clock::time_point t) {
  return Format(t, "%Y-%m-%dT%H:%M:%SZ");
}

std::string FormatUtcCompact(std::chrono::system_clock::time_point t) {
  return Format(t, "%Y%m%dT%H%M%SZ");
}

}  // namespace calbench
