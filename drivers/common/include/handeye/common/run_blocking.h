#pragma once
// Runs one coroutine to completion on an io_context from a thread that owns it (command-line
// tools, tests). Other work on the context (keep-alive loops) keeps its place and is left pending
// when the coroutine finishes; exceptions of the coroutine are rethrown here.
#include <boost/asio/awaitable.hpp>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/use_future.hpp>

#include <chrono>
#include <future>

namespace handeye {

template <class T>
T run_blocking(boost::asio::io_context& io, boost::asio::awaitable<T> task) {
  auto result = boost::asio::co_spawn(io, std::move(task), boost::asio::use_future);
  while (result.wait_for(std::chrono::seconds(0)) != std::future_status::ready) {
    if (io.stopped()) io.restart();
    io.run_one();
  }
  return result.get();
}

}  // namespace handeye
