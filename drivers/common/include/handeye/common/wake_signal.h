#pragma once
// An event that coroutines wait for, in place of polling: wait_for() returns when notify_all() is
// called or when the timeout passes, whichever is first. One timer per waiter, cancelled by the
// notification. Single-threaded (the io_context's thread); the signal must outlive its waiters,
// which the owners ensure by keeping it in the state their coroutines hold.
#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/awaitable.hpp>
#include <boost/asio/redirect_error.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/use_awaitable.hpp>

#include <algorithm>
#include <chrono>
#include <memory>
#include <vector>

namespace handeye {

class WakeSignal {
 public:
  explicit WakeSignal(boost::asio::any_io_executor executor) : executor_(std::move(executor)) {}
  WakeSignal(const WakeSignal&) = delete;
  WakeSignal& operator=(const WakeSignal&) = delete;

  boost::asio::awaitable<void> wait_for(std::chrono::steady_clock::duration timeout) {
    auto timer = std::make_shared<boost::asio::steady_timer>(executor_, timeout);
    waiters_.push_back(timer);
    boost::system::error_code ec;
    co_await timer->async_wait(boost::asio::redirect_error(boost::asio::use_awaitable, ec));
    std::erase(waiters_, timer);
  }

  void notify_all() {
    for (auto& waiter : waiters_) waiter->cancel();
  }

  std::size_t waiters() const { return waiters_.size(); }

 private:
  boost::asio::any_io_executor executor_;
  std::vector<std::shared_ptr<boost::asio::steady_timer>> waiters_;
};

}  // namespace handeye
