#include "handeye/io/logging.h"

#include <gtest/gtest.h>
// <utility> first: Boost 1.74's awaitable.hpp uses std::exchange without including it.
#include <utility>

#include <spdlog/details/log_msg.h>
#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>
#include <boost/asio/co_spawn.hpp>
#include <boost/asio/io_context.hpp>
#include <boost/asio/use_awaitable.hpp>

#include <cstdlib>
#include <regex>
#include <sstream>
#include <stdexcept>

namespace handeye::logging {
namespace {

std::string format(Format f, spdlog::level::level_enum level, const char* text) {
  auto formatter = make_formatter(f);
  spdlog::details::log_msg msg("handeye", level, text);
  spdlog::memory_buf_t out;
  formatter->format(msg, out);
  return std::string(out.data(), out.size());
}

TEST(Logging, JournalLinesCarryTheSyslogPrefixAndNoTimestamp) {
  EXPECT_EQ(format(Format::journal, spdlog::level::err, "robot lost"), "<3>handeye: robot lost\n");
  EXPECT_EQ(format(Format::journal, spdlog::level::warn, "w"), "<4>handeye: w\n");
  EXPECT_EQ(format(Format::journal, spdlog::level::info, "i"), "<6>handeye: i\n");
  EXPECT_EQ(format(Format::journal, spdlog::level::debug, "d"), "<7>handeye: d\n");
  EXPECT_EQ(format(Format::journal, spdlog::level::critical, "c"), "<2>handeye: c\n");
}

TEST(Logging, HumanLinesAreTimestamped) {
  const auto line = format(Format::human, spdlog::level::info, "ready");
  EXPECT_TRUE(std::regex_match(line, std::regex(R"(\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d{3} info  handeye: ready\n)")))
      << line;
}

TEST(Logging, FormatFollowsJournalStream) {
  ::setenv("JOURNAL_STREAM", "8:12345", 1);
  EXPECT_EQ(format_from_environment(), Format::journal);
  ::unsetenv("JOURNAL_STREAM");
  EXPECT_EQ(format_from_environment(), Format::human);
}

TEST(Logging, LevelNames) {
  EXPECT_EQ(parse_level("debug"), spdlog::level::debug);
  EXPECT_EQ(parse_level("warn"), spdlog::level::warn);
  EXPECT_EQ(parse_level("error"), spdlog::level::err);
  EXPECT_EQ(parse_level("loud"), std::nullopt);
}

// asio::detached would drop these exceptions silently; the daemon's loops must leave a line.
TEST(Logging, AnExceptionEscapingABackgroundLoopIsLogged) {
  std::ostringstream captured;
  const auto previous = spdlog::default_logger();
  spdlog::set_default_logger(
      std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::ostream_sink_mt>(captured)));
  boost::asio::io_context io;
  boost::asio::co_spawn(
      io,
      []() -> boost::asio::awaitable<void> {
        throw std::runtime_error("queue lost");
        co_return;
      },
      log_escaped_exception("the test loop"));
  boost::asio::co_spawn(
      io, []() -> boost::asio::awaitable<void> { co_return; }, log_escaped_exception("a loop that ends well"));
  io.run();
  spdlog::set_default_logger(previous);
  EXPECT_NE(captured.str().find("the test loop ended on an unexpected exception: queue lost"), std::string::npos)
      << captured.str();
  EXPECT_EQ(captured.str().find("ends well"), std::string::npos) << captured.str();
}

}  // namespace
}  // namespace handeye::logging
