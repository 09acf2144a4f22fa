// In-process stand-in for the libgpiod 1.6 C API (see gpiod_standin.h).
// Only what a stepper stage needs is simulated; functions libgpiodcxx links
// against but calbench never reaches fail with ENOTSUP.
#include "tests/rigs/gpiod/gpiod_standin.h"

#include <gpiod.h>

#include <cerrno>
#include <cmath>
#include <deque>
#include <memory>
#include <vector>

struct gpiod_line {
  gpiod_chip* chip = nullptr;
  unsigned offset = 0;
  bool requested = false, output = false, active_low = false, events = false;
  std::string consumer;
  bool last_logical = false;  // for edge detection on inputs
  std::deque<gpiod_line_event> pending;
};

struct gpiod_chip {
  std::string name;
  std::vector<gpiod_line> lines;
};

namespace calbench::rigs::standin {
namespace {

struct Board {
  Wiring wiring;
  std::shared_ptr<SimCarriage> carriage = std::make_shared<SimCarriage>(SimStageConfig{.steps_per_unit = 1});
  std::function<double()> now = [] { return 0.0; };
  // Physical output levels (shared by every open chip handle).
  std::vector<int> out_level = std::vector<int>(64, 0);
  double dir_changed = -1e9, step_rise = -1e9, step_fall = -1e9;
  PulseStats stats;
  int open_chips = 0;
  std::vector<gpiod_chip*> chips;
};

Board& B() {
  static Board board;
  return board;
}

// Physical level of an input line, from the carriage.
int PhysicalInput(unsigned offset) {
  const Wiring& w = B().wiring;
  const AxisInputs in = B().carriage->inputs();
  if (offset == w.limit_min) return in.limit_min;
  if (offset == w.limit_max) return in.limit_max;
  if (offset == w.home) return in.home;
  if (offset == w.estop) return in.estop != w.estop_active_low;
  return 0;
}

int Physical(const gpiod_line& l) {
  return l.output ? B().out_level[l.offset] : PhysicalInput(l.offset);
}
int Logical(const gpiod_line& l) { return Physical(l) ^ (l.active_low ? 1 : 0); }

timespec Timestamp() {
  const double t = B().now();
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(std::floor(t));
  ts.tv_nsec = static_cast<long>((t - std::floor(t)) * 1e9);
  return ts;
}

// Queue edge events (logical, as the v1 kernel uAPI reports them) for every
// requested input whose level changed since the last look.
void SyncInputs() {
  for (gpiod_chip* c : B().chips) {
    for (gpiod_line& l : c->lines) {
      if (!l.requested || !l.events) continue;
      const bool v = Logical(l) != 0;
      if (v == l.last_logical) continue;
      l.last_logical = v;
      l.pending.push_back({Timestamp(), v ? GPIOD_LINE_EVENT_RISING_EDGE : GPIOD_LINE_EVENT_FALLING_EDGE});
    }
  }
}

bool MotorOn() {
  const Wiring& w = B().wiring;
  return B().out_level[w.enable] == (w.enable_active_low ? 0 : 1);
}

// The STEP/DIR/ENABLE driver chip.
void OnOutput(unsigned offset, int old_level, int level) {
  Board& b = B();
  const double t = b.now();
  if (offset == b.wiring.dir && level != old_level) b.dir_changed = t;
  if (offset != b.wiring.step || level == old_level) return;
  if (level == 1) {
    b.stats.min_dir_setup = std::min(b.stats.min_dir_setup, t - b.dir_changed);
    if (b.stats.pulses > 0) b.stats.min_low = std::min(b.stats.min_low, t - b.step_fall);
    b.step_rise = t;
    ++b.stats.pulses;
    if (MotorOn()) b.carriage->step(b.out_level[b.wiring.dir] ? 1 : -1, t);
    SyncInputs();
  } else {
    b.stats.min_high = std::min(b.stats.min_high, t - b.step_rise);
    b.step_fall = t;
  }
}

gpiod_chip* OpenChip(const std::string& descr) {
  const std::string& name = B().wiring.chip;
  if (descr != name && descr != "/dev/" + name) {
    errno = ENOENT;
    return nullptr;
  }
  auto* c = new gpiod_chip{name, std::vector<gpiod_line>(B().wiring.num_lines)};
  for (unsigned i = 0; i < c->lines.size(); ++i) c->lines[i] = gpiod_line{.chip = c, .offset = i};
  B().chips.push_back(c);
  ++B().open_chips;
  return c;
}

int NotSupported() {
  errno = ENOTSUP;
  return -1;
}

}  // namespace

SimCarriage& Reset(const Wiring& wiring, const SimStageConfig& physics,
                   std::function<double()> now) {
  Board& b = B();
  b.wiring = wiring;
  b.carriage = std::make_shared<SimCarriage>(physics);
  b.now = std::move(now);
  b.out_level.assign(64, 0);
  b.stats = {};
  b.dir_changed = b.step_rise = b.step_fall = -1e9;
  return *b.carriage;
}
SimCarriage& Carriage() { return *B().carriage; }
PulseStats Stats() { return B().stats; }
bool MotorEnabled() { return MotorOn(); }
int OpenChips() { return B().open_chips; }

}  // namespace calbench::rigs::standin

using namespace calbench::rigs::standin;

extern "C" {

gpiod_chip* gpiod_chip_open(const char* path) { return OpenChip(path); }
gpiod_chip* gpiod_chip_open_by_name(const char* name) { return OpenChip(name); }
gpiod_chip* gpiod_chip_open_by_label(const char* label) { return OpenChip(label); }
gpiod_chip* gpiod_chip_open_by_number(unsigned num) { return OpenChip("gpiochip" + std::to_string(num)); }
gpiod_chip* gpiod_chip_open_lookup(const char* descr) { return OpenChip(descr); }

void gpiod_chip_close(gpiod_chip* chip) {
  auto& chips = B().chips;
  std::erase(chips, chip);
  --B().open_chips;
  delete chip;
}

const char* gpiod_chip_name(gpiod_chip* chip) { return chip->name.c_str(); }
const char* gpiod_chip_label(gpiod_chip* chip) { return chip->name.c_str(); }
unsigned gpiod_chip_num_lines(gpiod_chip* chip) { return static_cast<unsigned>(chip->lines.size()); }

gpiod_line* gpiod_chip_get_line(gpiod_chip* chip, unsigned offset) {
  if (offset >= chip->lines.size()) {
    errno = EINVAL;
    return nullptr;
  }
  return &chip->lines[offset];
}

gpiod_line* gpiod_chip_find_line(gpiod_chip*, const char*) {
  errno = ENOENT;
  return nullptr;
}

gpiod_chip_iter* gpiod_chip_iter_new(void) {
  errno = ENOTSUP;
  return nullptr;
}
void gpiod_chip_iter_free_noclose(gpiod_chip_iter*) {}
gpiod_chip* gpiod_chip_iter_next_noclose(gpiod_chip_iter*) { return nullptr; }
gpiod_line_iter* gpiod_line_iter_new(gpiod_chip*) {
  errno = ENOTSUP;
  return nullptr;
}
void gpiod_line_iter_free(gpiod_line_iter*) {}
gpiod_line* gpiod_line_iter_next(gpiod_line_iter*) { return nullptr; }

unsigned gpiod_line_offset(gpiod_line* line) { return line->offset; }
const char* gpiod_line_name(gpiod_line*) { return nullptr; }
const char* gpiod_line_consumer(gpiod_line* line) {
  return line->requested ? line->consumer.c_str() : nullptr;
}
int gpiod_line_direction(gpiod_line* line) {
  return line->output ? GPIOD_LINE_DIRECTION_OUTPUT : GPIOD_LINE_DIRECTION_INPUT;
}
int gpiod_line_active_state(gpiod_line* line) {
  return line->active_low ? GPIOD_LINE_ACTIVE_STATE_LOW : GPIOD_LINE_ACTIVE_STATE_HIGH;
}
int gpiod_line_bias(gpiod_line*) { return GPIOD_LINE_BIAS_AS_IS; }
bool gpiod_line_is_used(gpiod_line* line) { return line->requested; }
bool gpiod_line_is_open_drain(gpiod_line*) { return false; }
bool gpiod_line_is_open_source(gpiod_line*) { return false; }
bool gpiod_line_is_requested(gpiod_line* line) { return line->requested; }
int gpiod_line_update(gpiod_line*) { return 0; }

int gpiod_line_request_bulk(gpiod_line_bulk* bulk, const gpiod_line_request_config* config,
                            const int* default_vals) {
  for (unsigned i = 0; i < bulk->num_lines; ++i) {
    if (bulk->lines[i]->requested) {
      errno = EBUSY;
      return -1;
    }
  }
  const int t = config->request_type;
  for (unsigned i = 0; i < bulk->num_lines; ++i) {
    gpiod_line& l = *bulk->lines[i];
    l.requested = true;
    l.consumer = config->consumer ? config->consumer : "";
    l.active_low = (config->flags & GPIOD_LINE_REQUEST_FLAG_ACTIVE_LOW) != 0;
    l.output = t == GPIOD_LINE_REQUEST_DIRECTION_OUTPUT;
    l.events = t == GPIOD_LINE_REQUEST_EVENT_BOTH_EDGES || t == GPIOD_LINE_REQUEST_EVENT_RISING_EDGE ||
               t == GPIOD_LINE_REQUEST_EVENT_FALLING_EDGE;
    l.pending.clear();
    if (l.output) {
      const int old = B().out_level[l.offset];
      B().out_level[l.offset] = (default_vals ? default_vals[i] != 0 : 0) ^ (l.active_low ? 1 : 0);
      OnOutput(l.offset, old, B().out_level[l.offset]);
    }
    l.last_logical = Logical(l) != 0;
  }
  return 0;
}

void gpiod_line_release_bulk(gpiod_line_bulk* bulk) {
  for (unsigned i = 0; i < bulk->num_lines; ++i) {
    bulk->lines[i]->requested = bulk->lines[i]->events = false;
    bulk->lines[i]->pending.clear();
  }
}

int gpiod_line_get_value_bulk(gpiod_line_bulk* bulk, int* values) {
  SyncInputs();
  for (unsigned i = 0; i < bulk->num_lines; ++i) {
    if (!bulk->lines[i]->requested) {
      errno = EPERM;
      return -1;
    }
    values[i] = Logical(*bulk->lines[i]);
  }
  return 0;
}

int gpiod_line_set_value_bulk(gpiod_line_bulk* bulk, const int* values) {
  for (unsigned i = 0; i < bulk->num_lines; ++i) {
    gpiod_line& l = *bulk->lines[i];
    if (!l.requested || !l.output) {
      errno = EPERM;
      return -1;
    }
    const int old = B().out_level[l.offset];
    B().out_level[l.offset] = (values[i] != 0) ^ (l.active_low ? 1 : 0);
    OnOutput(l.offset, old, B().out_level[l.offset]);
  }
  return 0;
}

int gpiod_line_set_config_bulk(gpiod_line_bulk*, int, int, const int*) { return NotSupported(); }
int gpiod_line_set_flags_bulk(gpiod_line_bulk*, int) { return NotSupported(); }
int gpiod_line_set_direction_input_bulk(gpiod_line_bulk*) { return NotSupported(); }
int gpiod_line_set_direction_output_bulk(gpiod_line_bulk*, const int*) { return NotSupported(); }

// Simulated time never passes while waiting: report what is pending now.
int gpiod_line_event_wait_bulk(gpiod_line_bulk* bulk, const timespec*, gpiod_line_bulk* event_bulk) {
  SyncInputs();
  if (event_bulk) event_bulk->num_lines = 0;
  int ready = 0;
  for (unsigned i = 0; i < bulk->num_lines; ++i) {
    gpiod_line* l = bulk->lines[i];
    if (!l->events) {
      errno = EPERM;
      return -1;
    }
    if (l->pending.empty()) continue;
    ++ready;
    if (event_bulk) event_bulk->lines[event_bulk->num_lines++] = l;
  }
  return ready > 0 ? 1 : 0;
}

int gpiod_line_event_read(gpiod_line* line, gpiod_line_event* event) {
  if (line->pending.empty()) {
    errno = EAGAIN;  // the real call would block; calbench only reads after a wait
    return -1;
  }
  *event = line->pending.front();
  line->pending.pop_front();
  return 0;
}

int gpiod_line_event_read_multiple(gpiod_line* line, gpiod_line_event* events, unsigned n) {
  unsigned k = 0;
  for (; k < n && !line->pending.empty(); ++k) gpiod_line_event_read(line, &events[k]);
  return static_cast<int>(k);
}

int gpiod_line_event_get_fd(gpiod_line*) { return NotSupported(); }

}  // extern "C"
