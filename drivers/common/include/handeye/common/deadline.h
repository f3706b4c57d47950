#pragma once
// A deadline for one asynchronous operation, in the style of the Asio timeout examples: when the
// timer fires first it runs `on_expire` (typically closing or cancelling the socket), which makes
// the pending operation complete with operation_aborted. The caller then checks expired() to
// report a TimeoutError instead of a generic abort.
#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/steady_timer.hpp>

#include <chrono>
#include <functional>
#include <memory>

namespace handeye {

class Deadline {
 public:
  Deadline(const boost::asio::any_io_executor& executor, std::chrono::steady_clock::duration timeout,
           std::function<void()> on_expire)
      : state_(std::make_shared<State>(executor)) {
    state_->on_expire = std::move(on_expire);
    state_->timer.expires_after(timeout);
    // The handler holds the state, not `this`: it may run after the Deadline is gone.
    state_->timer.async_wait([state = state_](const boost::system::error_code& ec) {
      if (ec || !state->armed) return;
      state->expired = true;
      if (state->on_expire) state->on_expire();
    });
  }
  Deadline(const Deadline&) = delete;
  Deadline& operator=(const Deadline&) = delete;
  ~Deadline() {
    // A destructor must not throw (it may run during unwinding): a timer that cannot be cancelled
    // is disarmed anyway and its handler returns without calling on_expire.
    try {
      disarm();
    } catch (...) {
    }
  }

  // Stops the deadline from firing; safe to call more than once.
  void disarm() {
    state_->armed = false;
    state_->on_expire = nullptr;
    state_->timer.cancel();
  }
  bool expired() const { return state_->expired; }

 private:
  struct State {
    explicit State(const boost::asio::any_io_executor& ex) : timer(ex) {}
    boost::asio::steady_timer timer;
    std::function<void()> on_expire;
    bool armed = true;
    bool expired = false;
  };
  std::shared_ptr<State> state_;
};

}  // namespace handeye
