#include "hw/lamp_bank.h"

#include <unistd.h>

#include <algorithm>
#include <csignal>
#include <thread>

#include "core/log.h"

namespace srf::hw {
namespace {

// The live banks, for the signal watcher.
std::mutex g_banks_mu;
std::vector<LampBank*>& Banks() {
  static std::vector<LampBank*> banks;
  return banks;
}

int g_signal_pipe[2] = {-1, -1};

extern "C" void OnSignal(int sig) {
  const unsigned char byte = static_cast<unsigned char>(sig);
  // write() is async-signal-safe; the watcher thread does the rest.
  [[maybe_unused]] ssize_t n = write(g_signal_pipe[1], &byte, 1);
}

void WatchSignals() {
  unsigned char sig = 0;
  while (read(g_signal_pipe[0], &sig, 1) != 1) {
  }
  {
    std::lock_guard l(g_banks_mu);
    for (LampBank* b : Banks()) b->AllOff();
  }
  // End the process the way the signal would have: default action, then re-raise.
  std::signal(sig, SIG_DFL);
  std::raise(sig);
}

}  // namespace

LampBank::LampBank(std::vector<Lamp> lamps) : lamps_(std::move(lamps)) {
  std::lock_guard l(g_banks_mu);
  Banks().push_back(this);
}

LampBank::~LampBank() {
  {
    std::lock_guard l(g_banks_mu);
    auto& b = Banks();
    b.erase(std::remove(b.begin(), b.end(), this), b.end());
  }
  AllOff();
}

void LampBank::Set(int lamp, bool on) {
  std::lock_guard l(mu_);
  lamps_.at(lamp).line->Set(on);
}

bool LampBank::IsOn(int lamp) {
  std::lock_guard l(mu_);
  return lamps_.at(lamp).line->Get();
}

void LampBank::AllOff() noexcept {
  std::lock_guard l(mu_);
  for (auto& lamp : lamps_) {
    try {
      lamp.line->Set(false);
    } catch (const std::exception& e) {
      spdlog::error("lamp {} ({}): could not turn off: {}", lamp.id, lamp.line->Describe(),
                    e.what());
    }
  }
}

void InstallLampSignalHandlers() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (pipe(g_signal_pipe) != 0) {
      spdlog::error(
          "cannot create the signal pipe: lamps will not be turned off on SIGINT/SIGTERM");
      return;
    }
    std::thread(WatchSignals).detach();
    struct sigaction sa = {};
    sa.sa_handler = OnSignal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
  });
}

TriggerLine::TriggerLine(std::unique_ptr<GpioLine> line, std::shared_ptr<Clock> clock)
    : line_(std::move(line)), clock_(std::move(clock)) {}

double TriggerLine::Pulse(double width_s) {
  line_->Set(true);
  const double t_on = clock_->Now();
  // The measured width is width_s plus the sleep's overshoot and the falling Set()'s latency.
  clock_->SleepFor(width_s);
  line_->Set(false);
  return clock_->Now() - t_on;
}

}  // namespace srf::hw
