#pragma once
// The sensor's commissioning check (docs/commissioning.md): connect with the Gocator driver and
// run, in order, reachable, protocol and firmware, model, states, job configuration, profiles,
// rate, drops and clock. Each step is a line of the report; a step that cannot run after an earlier
// failure is skipped. The sensor is left as it was found (acquisition stopped again when the check
// started it), and the connection is closed at the end.
#include "handeye/check/check_report.h"
#include "handeye/gocator/client.h"

#include <boost/asio/any_io_executor.hpp>
#include <boost/asio/awaitable.hpp>

#include <chrono>
#include <cstddef>

namespace handeye::check {

struct SensorCheckOptions {
  gocator::ClientConfig client;  // check_job is ignored: the job is a step of its own
  std::size_t profiles = 50;     // captured for the profiles, rate, drops and clock steps
  std::chrono::milliseconds capture_timeout{5000};
  double min_rate_fraction = 0.9;  // measured rate / the job's frame rate below this fails
  // Get Timestamp and the profiles' stamps must agree within this, and the sensor clock must
  // advance with the host's to within clock_rate_tolerance over the capture.
  std::chrono::milliseconds clock_offset_tolerance{50};
  double clock_rate_tolerance = 0.01;
};

boost::asio::awaitable<CheckReport> check_sensor(boost::asio::any_io_executor executor, SensorCheckOptions options);

}  // namespace handeye::check
