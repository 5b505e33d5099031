#pragma once
/// @file interrupt.hpp
/// Stopping a writer cleanly on SIGINT/SIGTERM (pkmx merge, pkmx export). The command installs
/// StopOnSignals; its handler only records the signal (async-signal-safe). Writers call
/// throw_if_stopped() at their interruption points: every HDF5 dataset write of the storage
/// layer, AtomicFile::commit just before its rename, each file an export writes and the export's
/// rename. It throws Interrupted, so the usual unwinding (AtomicFile, the export's staging folder)
/// removes whatever was half written, and the command exits 128 + signal (130, 143). Without
/// StopOnSignals nothing is ever requested: explore and optimise stop their own way (after the
/// blocks or generations in flight, keeping their checkpoint).

#include <stdexcept>

namespace pkmx {

/// Thrown at an interruption point once a stop was requested.
class Interrupted : public std::runtime_error {
 public:
  explicit Interrupted(int signal);
  [[nodiscard]] int signal() const noexcept { return signal_; }

 private:
  int signal_;
};

/// Records a stop request (a signal number > 0). Async-signal-safe.
void request_stop(int signal) noexcept;
/// The signal of the pending stop request, 0 when none.
[[nodiscard]] int stop_signal() noexcept;
/// Throws Interrupted when a stop was requested.
void throw_if_stopped();

/// For its lifetime: SIGINT and SIGTERM request a stop (no earlier request pending); the
/// previous handlers are restored, and the request cleared, on destruction.
class StopOnSignals {
 public:
  StopOnSignals();
  ~StopOnSignals();
  StopOnSignals(const StopOnSignals&) = delete;
  StopOnSignals& operator=(const StopOnSignals&) = delete;

 private:
  void (*int_)(int);
  void (*term_)(int);
};

}  // namespace pkmx
