// Gocator driver benchmarks.
//   BM_DecodeStream1280:     data sets (stamp + 1280-point uniform profile) through the stream
//                            decoder in memory; bytes/s is the decode throughput (target 1 GB/s).
//   BM_ProfilePoints1280:    only the range -> (x, z) mm conversion of one profile.
//   BM_EndToEndLoopback:     mock sensor (own thread) -> TCP loopback -> client -> next_profile();
//                            profiles/s (target 100 000/s) with lost/dropped counters (target 0).
//   BM_MillionProfilesMemory: one million profiles end to end; RSS at 10 %, 50 % and 100 %.

#include "handeye/common/run_blocking.h"
#include "handeye/gocator/client.h"
#include "handeye/gocator/data_codec.h"
#include "handeye/gocator/data_encode.h"
#include "handeye/gocator/sensor_geometry.h"
#include "handeye/mock/mock_gocator.h"

#include <benchmark/benchmark.h>
#include <boost/asio/io_context.hpp>

#include <cmath>
#include <fstream>
#include <future>
#include <random>
#include <string>
#include <thread>

namespace go = handeye::gocator;
namespace mock = handeye::mock;
using namespace std::chrono_literals;

namespace {

// A sphere-like cut: about 60 % of the 1280 points valid, the rest -32768.
std::vector<std::int16_t> sample_ranges() {
  std::vector<std::int16_t> r(go::g2340::kPointsPerProfile);
  for (std::size_t i = 0; i < r.size(); ++i) {
    const double u = (static_cast<double>(i) - 640.0) / 400.0;
    r[i] = std::abs(u) < 1.0 ? static_cast<std::int16_t>(20000.0 * std::sqrt(1.0 - u * u) - 8000.0) : go::kInvalidRange;
  }
  return r;
}

std::vector<std::uint8_t> sample_stream(std::size_t sets) {
  const auto ranges = sample_ranges();
  go::ProfileAttributes a;
  a.attr_size = 48;
  a.count = 1;
  a.width = static_cast<std::uint32_t>(ranges.size());
  a.x_scale_nm = 151839;
  a.z_scale_nm = 3300;
  a.x_offset_um = -97000;
  std::vector<std::uint8_t> stream;
  for (std::size_t i = 0; i < sets; ++i) {
    go::Stamp s;
    s.frame_index = i;
    s.timestamp = i * 200;
    go::append_stamp_message(stream, 0, std::span<const go::Stamp>(&s, 1), false);
    go::append_uniform_profile_message(stream, a, ranges, true);
  }
  return stream;
}

void BM_DecodeStream1280(benchmark::State& state) {
  const auto stream = sample_stream(256);
  std::size_t profiles = 0;
  go::DataStreamDecoder decoder([&](go::DataSet& set) { profiles += set.profiles.size(); });
  for (auto _ : state) {
    decoder.feed(stream);
    benchmark::ClobberMemory();
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * stream.size()));
  state.SetItemsProcessed(static_cast<std::int64_t>(profiles));
}
BENCHMARK(BM_DecodeStream1280);

void BM_ProfilePoints1280(benchmark::State& state) {
  const auto stream = sample_stream(1);
  const auto header = go::peek_message_header(std::span<const std::uint8_t>(stream).subspan(70));
  const auto message = std::span<const std::uint8_t>(stream).subspan(70, header->size);
  const auto view = go::decode_uniform_profile(message);
  std::vector<std::array<double, 2>> points;
  for (auto _ : state) {
    go::uniform_profile_points(view, 0, points);
    benchmark::DoNotOptimize(points.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * message.size()));
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()));
}
BENCHMARK(BM_ProfilePoints1280);

long rss_kb() {
  std::ifstream status("/proc/self/status");
  std::string key;
  while (status >> key) {
    if (key == "VmRSS:") {
      long kb = 0;
      status >> kb;
      return kb;
    }
    status.ignore(4096, '\n');
  }
  return -1;
}

// The mock runs on its own thread and io_context (a second core plays the sensor).
class MockThread {
 public:
  MockThread() {
    std::promise<std::array<std::uint16_t, 3>> ports;
    auto f = ports.get_future();
    thread_ = std::thread([this, &ports] {
      mock::MockGocatorConfig c;
      c.rate_hz = 0;  // as fast as the client reads
      c.health_interval = 1000ms;
      mock::MockGocator sensor(io_.get_executor(), c);
      ports.set_value({sensor.control_port(), sensor.data_port(), sensor.health_port()});
      auto guard = boost::asio::make_work_guard(io_);
      io_.run();
      frames_dropped_ = sensor.frames_dropped();
    });
    ports_ = f.get();
  }
  ~MockThread() {
    io_.stop();
    thread_.join();
  }
  go::ClientConfig client_config() const {
    go::ClientConfig c;
    c.control_port = ports_[0];
    c.data_port = ports_[1];
    c.health_port = ports_[2];
    c.queue_capacity = 8192;
    return c;
  }

 private:
  boost::asio::io_context io_;
  std::thread thread_;
  std::array<std::uint16_t, 3> ports_{};
  std::uint64_t frames_dropped_ = 0;
};

boost::asio::awaitable<void> consume(go::Client& client, std::size_t n, std::size_t& points,
                                     const std::function<void(std::size_t)>& progress) {
  for (std::size_t i = 0; i < n; ++i) {
    const auto p = co_await client.next_profile(5000ms);
    points += p.points_mm.size();
    if (progress) progress(i + 1);
  }
}

void BM_EndToEndLoopback(benchmark::State& state) {
  const auto per_iteration = static_cast<std::size_t>(state.range(0));
  MockThread sensor;
  boost::asio::io_context io;
  go::Client client(io.get_executor(), sensor.client_config());
  handeye::run_blocking(io, client.connect());
  handeye::run_blocking(io, client.start());
  std::size_t points = 0;
  for (auto _ : state) handeye::run_blocking(io, consume(client, per_iteration, points, {}));
  const auto c = client.counters();
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations() * per_iteration));
  state.SetBytesProcessed(static_cast<std::int64_t>(c.bytes));
  state.counters["frames_lost"] = static_cast<double>(c.frames_lost);
  state.counters["queue_dropped"] = static_cast<double>(c.queue_dropped);
  state.counters["decode_errors"] = static_cast<double>(c.decode_errors);
  state.counters["points_per_profile"] =
      static_cast<double>(points) / static_cast<double>(state.iterations() * per_iteration);
  handeye::run_blocking(io, client.stop());
  client.close();
}
BENCHMARK(BM_EndToEndLoopback)->Arg(100000)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MillionProfilesMemory(benchmark::State& state) {
  constexpr std::size_t kProfiles = 1000000;
  for (auto _ : state) {
    MockThread sensor;
    boost::asio::io_context io;
    go::Client client(io.get_executor(), sensor.client_config());
    handeye::run_blocking(io, client.connect());
    handeye::run_blocking(io, client.start());
    std::size_t points = 0;
    long rss_10 = 0, rss_50 = 0;
    const long rss_start = rss_kb();
    handeye::run_blocking(io, consume(client, kProfiles, points, [&](std::size_t i) {
                            if (i == kProfiles / 10) rss_10 = rss_kb();
                            if (i == kProfiles / 2) rss_50 = rss_kb();
                          }));
    const long rss_end = rss_kb();
    const auto c = client.counters();
    state.counters["rss_start_kB"] = static_cast<double>(rss_start);
    state.counters["rss_10pct_kB"] = static_cast<double>(rss_10);
    state.counters["rss_50pct_kB"] = static_cast<double>(rss_50);
    state.counters["rss_end_kB"] = static_cast<double>(rss_end);
    state.counters["frames_lost"] = static_cast<double>(c.frames_lost);
    state.counters["queue_dropped"] = static_cast<double>(c.queue_dropped);
    state.counters["profiles"] = static_cast<double>(c.profiles);
    handeye::run_blocking(io, client.stop());
    client.close();
  }
}
BENCHMARK(BM_MillionProfilesMemory)->Iterations(1)->Unit(benchmark::kSecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
