#pragma once
// Reconnect delays, the one rule of every device client: start at `initial`, double after each
// failure up to `max`, and start over from `initial` only after a connection that lasted `stable`.
// A device that accepts and at once drops the connection (a crashed server behind a live port) is
// then retried with growing delays, not hammered. A little jitter keeps two clients from
// reconnecting in lock step.
#include <algorithm>
#include <chrono>
#include <optional>
#include <random>

namespace handeye {

struct BackoffPolicy {
  std::chrono::milliseconds initial{1000};
  std::chrono::milliseconds max{30000};
  double factor = 2.0;
  double jitter = 0.1;  // fraction of the delay, uniformly +-
  // A connection that lived this long proves the device healthy: the delays start over.
  std::chrono::milliseconds stable{10000};
};

class Backoff {
 public:
  explicit Backoff(BackoffPolicy policy = {}, unsigned seed = std::random_device{}()) : policy_(policy), rng_(seed) {}

  using Clock = std::chrono::steady_clock;

  // A connection is up. When it ends, next() starts over from `initial` if it lasted `stable`, and
  // goes on growing if it did not.
  void connected(Clock::time_point now = Clock::now()) { connected_at_ = now; }

  // The delay to wait before the next attempt; grows on every call until reset() or a stable
  // connection. `now`: when the connection (if any) ended.
  std::chrono::milliseconds next(Clock::time_point now = Clock::now()) {
    if (connected_at_) {
      if (now - *connected_at_ >= policy_.stable) reset();
      connected_at_.reset();
    }
    const double base = static_cast<double>(current_.count());
    std::uniform_real_distribution<double> spread(-policy_.jitter, policy_.jitter);
    const auto delay = std::chrono::milliseconds(static_cast<long long>(base * (1.0 + spread(rng_))));
    const double grown = base * policy_.factor;
    current_ = std::min(policy_.max, std::chrono::milliseconds(static_cast<long long>(grown)));
    ++attempts_;
    return std::max(std::chrono::milliseconds(0), delay);
  }
  void reset() {
    current_ = policy_.initial;
    attempts_ = 0;
    connected_at_.reset();
  }
  int attempts() const { return attempts_; }

 private:
  BackoffPolicy policy_;
  std::mt19937 rng_;
  std::chrono::milliseconds current_{policy_.initial};
  int attempts_ = 0;
  std::optional<Clock::time_point> connected_at_;
};

}  // namespace handeye
