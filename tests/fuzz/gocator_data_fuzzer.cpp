// Fuzzes the data/health channel decoder: framing, data sets, every message decoder. The first
// byte picks the chunk size the stream is fed in, so partial messages are exercised too. Only a
// DecodeError/ProtocolError may come out; anything else (or a broken invariant) is a finding.
#include "handeye/gocator/data_codec.h"

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <span>

namespace go = handeye::gocator;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  const std::size_t chunk = 1 + data[0] % 64;
  const std::span<const std::uint8_t> stream(data + 1, size - 1);
  go::DataStreamDecoder decoder([](go::DataSet& set) {
    if (set.profiles.size() > go::kMaxProfilesPerDataSet) std::abort();
    for (const auto& p : set.profiles) {
      for (const auto& pt : p.points_mm) {
        if (!std::isfinite(pt[0]) || !std::isfinite(pt[1])) std::abort();
      }
    }
    go::HealthIndicators h;
    for (const auto& m : set.health) go::apply_health(m, h);
  });
  try {
    for (std::size_t at = 0; at < stream.size(); at += chunk) {
      decoder.feed(stream.subspan(at, std::min(chunk, stream.size() - at)));
    }
  } catch (const handeye::ProtocolError&) {
    // malformed input is expected; the decoder must refuse further input until reset
    bool refused = false;
    try {
      decoder.decode();
    } catch (const handeye::ProtocolError&) {
      refused = true;
    }
    if (!refused) std::abort();
  }
  // The single-message decoders on the whole input, as a message of each known type.
  const std::span<const std::uint8_t> message(data, size);
  try {
    go::decode_stamp(message);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    const auto v = go::decode_uniform_profile(message);
    std::vector<std::array<double, 2>> points;
    for (std::size_t i = 0; i < v.attributes.count && i < 4; ++i) {
      go::uniform_profile_points(v, i, points);
      if (points.size() > v.attributes.width) std::abort();
    }
  } catch (const handeye::ProtocolError&) {
  }
  try {
    const auto v = go::decode_profile_point_cloud(message);
    std::vector<std::array<double, 2>> points;
    if (v.attributes.count > 0) go::point_cloud_points(v, 0, points);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_profile_intensity(message);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_measurement(message);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_health(message);
  } catch (const handeye::ProtocolError&) {
  }
  return 0;
}
