// UTC timestamps for provenance records and backup-file names.
#pragma once

#include <chrono>
#include <string>

namespace calbench {

// ISO-8601 UTC with whole seconds, e.g. "2026-12-13T02:47:10Z" (the
// provenance utc_time field). Sub-second parts are truncated, not rounded,
// so a record never claims a time later than the event.
std::string FormatUtcIso8601(std::chrono::system_clock::time_point t);

// The compact basic format "20261213T024710Z", safe in file names on every
// file system (no colons); used for "<name>.bak-<time>".
std::string FormatUtcCompact(std::chrono::system_clock::time_point t);

}  // namespace calbench
