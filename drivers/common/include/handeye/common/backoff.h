#pragma once
// Reconnect delays: start at `initial`, double after each failure up to `max`, back to `initial`
// after a success. A little jitter keeps two clients from reconnecting in lock step.
#include <algorithm>
#include <chrono>
#include <random>

namespace handeye {

struct BackoffPolicy {
  std::chrono::milliseconds initial{1000};
  std::chrono::milliseconds max{30000};
  double factor = 2.0;
  double jitter = 0.1;  // fraction of the delay, uniformly +-
};

class Backoff {
 public:
  explicit Backoff(BackoffPolicy policy = {}, unsigned seed = std::random_device{}()) : policy_(policy), rng_(seed) {}

  // The delay to wait before the next attempt; grows on every call until reset().
  std::chrono::milliseconds next() {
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
  }
  int attempts() const { return attempts_; }

 private:
  BackoffPolicy policy_;
  std::mt19937 rng_;
  std::chrono::milliseconds current_{policy_.initial};
  int attempts_ = 0;
};

}  // namespace handeye
