// The one reconnect rule of the device clients (handeye/common/backoff.h).
#include "handeye/common/backoff.h"

#include <gtest/gtest.h>

namespace handeye {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

BackoffPolicy exact() {
  BackoffPolicy p;
  p.initial = 100ms;
  p.max = 800ms;
  p.jitter = 0.0;
  p.stable = 10s;
  return p;
}

TEST(Backoff, GrowsByTheFactorUpToTheMaximum) {
  Backoff b(exact(), 1);
  EXPECT_EQ(b.next(), 100ms);
  EXPECT_EQ(b.next(), 200ms);
  EXPECT_EQ(b.next(), 400ms);
  EXPECT_EQ(b.next(), 800ms);
  EXPECT_EQ(b.next(), 800ms);
  EXPECT_EQ(b.attempts(), 5);
}

TEST(Backoff, AConnectionThatLastedStartsTheDelaysOver) {
  Backoff b(exact(), 1);
  const auto t0 = Clock::now();
  b.next();
  b.next();
  b.next();
  b.connected(t0);
  EXPECT_EQ(b.next(t0 + 10s), 100ms);
  EXPECT_EQ(b.next(t0 + 10s), 200ms);
}

TEST(Backoff, AConnectionDroppedAtOnceDoesNotStartTheDelaysOver) {
  // A device that accepts and drops: each short connection leaves the delays growing.
  Backoff b(exact(), 1);
  const auto t0 = Clock::now();
  EXPECT_EQ(b.next(t0), 100ms);
  b.connected(t0);
  EXPECT_EQ(b.next(t0 + 50ms), 200ms);
  b.connected(t0 + 1s);
  EXPECT_EQ(b.next(t0 + 2s), 400ms);
}

TEST(Backoff, JitterStaysWithinItsFraction) {
  BackoffPolicy p = exact();
  p.jitter = 0.1;
  Backoff b(p, 7);
  for (int i = 0; i < 50; ++i) {
    b.reset();
    const auto d = b.next();
    EXPECT_GE(d, 90ms);
    EXPECT_LE(d, 110ms);
  }
}

}  // namespace
}  // namespace handeye
