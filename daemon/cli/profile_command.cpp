// `handeye profile`: talks to a Gocator directly (no daemon). Connects, starts the sensor if it is
// stopped, prints N profiles as JSON lines or CSV, and stops the sensor again if it started it.
// A sensor that does not answer, refuses a command or sends garbage ends it with exit code 1.

#include "command.h"
#include "handeye/common/run_blocking.h"
#include "handeye/gocator/client.h"

#include <boost/asio/io_context.hpp>

#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

namespace handeye::cli {

namespace {

struct ProfileOptions {
  std::string host;
  std::uint16_t control_port = gocator::kDefaultControlPort;
  std::uint16_t data_port = gocator::kDefaultDataPort;
  std::uint16_t health_port = gocator::kDefaultHealthPort;
  std::size_t count = 1;
  std::string trigger = "free";
  std::string format = "jsonl";
  int timeout_ms = 5000;
};

// 0.1 um resolution is finer than the sensor's; %.4f keeps lines short and exact enough.
void print_jsonl(const gocator::Profile& p) {
  std::string line = "{\"frame\": " + std::to_string(p.frame_index) +
                     ", \"timestamp_us\": " + std::to_string(p.timestamp_us) +
                     ", \"source\": " + std::to_string(p.source) + ", \"points_mm\": [";
  char buffer[64];
  for (std::size_t i = 0; i < p.points_mm.size(); ++i) {
    std::snprintf(buffer, sizeof buffer, "%s[%.4f, %.4f]", i == 0 ? "" : ", ", p.points_mm[i][0], p.points_mm[i][1]);
    line += buffer;
  }
  line += "]}\n";
  std::fputs(line.c_str(), stdout);
}

void print_csv(const gocator::Profile& p) {
  for (const auto& pt : p.points_mm) {
    std::printf("%llu,%llu,%d,%.4f,%.4f\n", static_cast<unsigned long long>(p.frame_index),
                static_cast<unsigned long long>(p.timestamp_us), p.source, pt[0], pt[1]);
  }
}

boost::asio::awaitable<void> print_profiles(gocator::Client& sensor, const ProfileOptions& o) {
  co_await sensor.connect();
  const auto info = sensor.system_info();
  std::cerr << "handeye profile: Gocator " << info.model() << " serial " << info.serial_number << ", firmware "
            << info.firmware_string() << ", protocol " << int{sensor.protocol_version().major} << "."
            << int{sensor.protocol_version().minor} << "\n";
  const bool was_running = (co_await sensor.states()).running();
  if (!was_running) co_await sensor.start();
  const auto mode = o.trigger == "software" ? gocator::TriggerMode::software : gocator::TriggerMode::free;
  // The capture needs time for every profile; the timeout bounds the wait for each of them.
  const auto budget =
      std::chrono::milliseconds(o.timeout_ms) * static_cast<long>(std::max<std::size_t>(1, o.count / 1000 + 1));
  std::vector<gocator::Profile> profiles;
  std::exception_ptr failure;
  try {
    profiles = co_await sensor.capture(o.count, budget, mode);
  } catch (...) {
    failure = std::current_exception();
  }
  if (!was_running && sensor.state() == gocator::ConnectionState::ready) {
    try {
      co_await sensor.stop();
    } catch (const std::exception& e) {
      std::cerr << "handeye profile: could not stop the sensor again: " << e.what() << "\n";
      if (!failure) failure = std::current_exception();
    }
  }
  if (failure) std::rethrow_exception(failure);
  if (o.format == "csv") std::printf("frame,timestamp_us,source,x_mm,z_mm\n");
  for (const auto& p : profiles) {
    if (o.format == "csv") {
      print_csv(p);
    } else {
      print_jsonl(p);
    }
  }
  std::fflush(stdout);
  const auto c = sensor.counters();
  if (c.frames_lost > 0) std::cerr << "handeye profile: " << c.frames_lost << " frame(s) lost (frame index gaps)\n";
  sensor.close();
}

}  // namespace

void add_profile_command(CLI::App& root, Runner& selected) {
  auto options = std::make_shared<ProfileOptions>();
  auto* cmd = root.add_subcommand("profile", "Print profiles straight from a Gocator (no daemon)");
  cmd->add_option("--host", options->host, "Sensor address")->required();
  cmd->add_option("--control-port", options->control_port, "Control channel port")->capture_default_str();
  cmd->add_option("--data-port", options->data_port, "Data channel port")->capture_default_str();
  cmd->add_option("--health-port", options->health_port, "Health channel port")->capture_default_str();
  cmd->add_option("--count", options->count, "Number of profiles")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000000));
  cmd->add_option("--trigger", options->trigger,
                  "free (the sensor's own trigger) or software (one trigger per profile)")
      ->capture_default_str()
      ->check(CLI::IsMember({"free", "software"}));
  cmd->add_option("--format", options->format, "jsonl (one object per profile) or csv (one row per point)")
      ->capture_default_str()
      ->check(CLI::IsMember({"jsonl", "csv"}));
  cmd->add_option("--timeout-ms", options->timeout_ms, "Timeout of each command and of the capture")
      ->capture_default_str()
      ->check(CLI::Range(1, 3600000));
  cmd->callback([options, &selected] {
    selected = [options] {
      boost::asio::io_context io;
      gocator::ClientConfig config;
      config.host = options->host;
      config.control_port = options->control_port;
      config.data_port = options->data_port;
      config.health_port = options->health_port;
      config.connect_timeout = std::chrono::milliseconds(options->timeout_ms);
      config.command_timeout = std::chrono::milliseconds(options->timeout_ms);
      auto sensor = std::make_unique<gocator::Client>(io.get_executor(), config);
      try {
        run_blocking(io, print_profiles(*sensor, *options));
      } catch (const std::exception& e) {
        std::cerr << "handeye profile: " << e.what() << "\n";
        return static_cast<int>(kFailed);
      }
      return static_cast<int>(kOk);
    };
  });
}

}  // namespace handeye::cli
