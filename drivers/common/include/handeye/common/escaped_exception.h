#pragma once
// The completion handler for every background coroutine (co_spawn) of handeye. asio::detached
// drops an exception that escapes a coroutine without a word, which would leave a dead loop
// looking alive; this one logs it as an error naming the loop. Loops handle their expected
// errors themselves: whatever arrives here is a bug to be seen in the log.
#include <spdlog/spdlog.h>

#include <exception>

namespace handeye {

struct LogEscapedException {
  const char* loop;
  void operator()(const std::exception_ptr& escaped) const {
    if (!escaped) return;
    try {
      std::rethrow_exception(escaped);
    } catch (const std::exception& e) {
      spdlog::error("{} ended on an unexpected exception: {}", loop, e.what());
    } catch (...) {
      spdlog::error("{} ended on an unexpected exception of an unknown type", loop);
    }
  }
};
inline LogEscapedException log_escaped_exception(const char* loop) {
  return {loop};
}

}  // namespace handeye
