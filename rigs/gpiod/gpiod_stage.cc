#include "rigs/gpiod/gpiod_stage.h"

#include <array>

#include "rigs/motion/device.h"

namespace calbench::rigs {

bool GpiodStageConfig::set_active_low(const std::string& line) {
  const std::array<std::pair<const char*, bool*>, 7> flags = {{
      {"step", &step_active_low}, {"dir", &dir_active_low}, {"enable", &enable_active_low},
      {"limit_min", &limit_min_active_low}, {"limit_max", &limit_max_active_low},
      {"home", &home_active_low}, {"estop", &estop_active_low}}};
  for (const auto& [name, flag] : flags) {
    if (line == name) {
      *flag = true;
      return true;
    }
  }
  return false;
}

namespace {

class GpiodStepDriver final : public StepDriver {
 public:
  GpiodStepDriver(std::string device, GpiodStageConfig config, std::shared_ptr<Clock> clock)
      : device_(std::move(device)), c_(std::move(config)), clock_(std::move(clock)) {}

  void open() override {
    lines_ = OpenGpioChip(device_, c_.chip, c_.consumer);
    const GpiodLineOffsets& o = c_.lines;
    lines_->request_output(o.enable, c_.enable_active_low, false);  // motor off until enable()
    lines_->request_output(o.dir, c_.dir_active_low, true);
    lines_->request_output(o.step, c_.step_active_low, false);
    direction_ = 1;
    const std::array<std::pair<unsigned, bool>, 4> in = {{{o.limit_min, c_.limit_min_active_low},
                                                          {o.limit_max, c_.limit_max_active_low},
                                                          {o.home, c_.home_active_low},
                                                          {o.estop, c_.estop_active_low}}};
    for (size_t i = 0; i < in.size(); ++i) {
      lines_->request_input(in[i].first, in[i].second);
      inputs_[i] = {in[i].first, lines_->get(in[i].first)};
    }
  }

  void close() override { lines_.reset(); }

  void enable(bool on) override { outputs().set(c_.lines.enable, on); }

  void set_direction(int direction) override {
    if ((direction > 0) == (direction_ > 0)) return;
    outputs().set(c_.lines.dir, direction > 0);
    direction_ = direction;
    clock_->sleep_for(c_.pulse.dir_setup);  // driver latches DIR on the STEP rising edge
  }

  void step() override {
    GpioLines& l = outputs();
    l.set(c_.lines.step, true);
    clock_->sleep_for(c_.pulse.step_high);
    l.set(c_.lines.step, false);
    clock_->sleep_for(c_.pulse.step_low);
  }

  AxisInputs inputs() override {
    AxisInputs a;
    a.limit_min = poll(inputs_[0]);
    a.limit_max = poll(inputs_[1]);
    a.home = poll(inputs_[2]);
    a.estop = poll(inputs_[3]);
    return a;
  }

 private:
  struct Input {
    unsigned offset = 0;
    bool level = false;  // cached logical level
  };

  GpioLines& outputs() {
    if (!lines_) throw DeviceError(device_, "GPIO lines not open (configure() first)");
    return *lines_;
  }

  // Every level change raises an edge event, so the cached level is only
  // re-read when events arrived. A rising edge with the line inactive again
  // was a contact shorter than the poll period: report it active once.
  bool poll(Input& in) {
    const GpioLines::Edges e = outputs().drain_events(in.offset);
    if (e.rising + e.falling == 0) return in.level;
    in.level = lines_->get(in.offset);
    return in.level || e.rising > 0;
  }

  std::string device_;
  GpiodStageConfig c_;
  std::shared_ptr<Clock> clock_;
  std::unique_ptr<GpioLines> lines_;
  std::array<Input, 4> inputs_{};
  int direction_ = 1;
};

}  // namespace

std::unique_ptr<StepDriver> MakeGpiodStepDriver(const std::string& device,
                                                const GpiodStageConfig& config,
                                                std::shared_ptr<Clock> clock) {
  return std::make_unique<GpiodStepDriver>(device, config, std::move(clock));
}

}  // namespace calbench::rigs
