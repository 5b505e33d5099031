#include "storage/interrupt.hpp"

#include <atomic>
#include <csignal>
#include <string>

namespace pkmx {
namespace {

std::atomic<int> g_stop{0};
static_assert(std::atomic<int>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void on_stop_signal(int signal) { g_stop.store(signal); }

}  // namespace

Interrupted::Interrupted(int signal)
    : std::runtime_error("interrupted by signal " + std::to_string(signal)), signal_(signal) {}

void request_stop(int signal) noexcept { g_stop.store(signal); }

int stop_signal() noexcept { return g_stop.load(); }

void throw_if_stopped() {
  if (const int signal = g_stop.load()) throw Interrupted(signal);
}

StopOnSignals::StopOnSignals() {
  g_stop.store(0);
  int_ = std::signal(SIGINT, on_stop_signal);
  term_ = std::signal(SIGTERM, on_stop_signal);
}

StopOnSignals::~StopOnSignals() {
  std::signal(SIGINT, int_ == SIG_ERR ? SIG_DFL : int_);
  std::signal(SIGTERM, term_ == SIG_ERR ? SIG_DFL : term_);
  g_stop.store(0);
}

}  // namespace pkmx
