#pragma once
// The sensor side of the data and health channels: builds messages as a Gocator sends them.
// Used by the mock sensor, the tests and the benchmarks. Pure.
#include "handeye/gocator/data_codec.h"

#include <cstdint>
#include <span>
#include <vector>

namespace handeye::gocator {

// Appends one stamp message. stamp_size 56 (4.x) or 64 (with PTP time) or larger (zero padded).
void append_stamp_message(std::vector<std::uint8_t>& out, std::uint8_t source, std::span<const Stamp> stamps, bool last,
                          std::uint16_t stamp_size = kStampSize4x);

// Appends a uniform profile message with attributes.count x attributes.width ranges.
// attributes.attr_size: 32 (4.x), 40 (+stream step), 48 (+arrayed) or more (zero padded).
void append_uniform_profile_message(std::vector<std::uint8_t>& out, const ProfileAttributes& attributes,
                                    std::span<const std::int16_t> ranges, bool last);

// Points are (x, z) raw pairs, count x width of them.
void append_point_cloud_message(std::vector<std::uint8_t>& out, const ProfileAttributes& attributes,
                                std::span<const std::array<std::int16_t, 2>> points, bool last);

void append_profile_intensity_message(std::vector<std::uint8_t>& out, const ProfileAttributes& attributes,
                                      std::span<const std::uint8_t> intensities, bool last);

void append_measurement_message(std::vector<std::uint8_t>& out, std::uint16_t id, std::span<const Measurement> values,
                                bool last);

void append_health_message(std::vector<std::uint8_t>& out, std::uint8_t source,
                           std::span<const HealthIndicator> indicators, bool last);

// A message of any type with an opaque body (unknown types, fault injection).
void append_raw_message(std::vector<std::uint8_t>& out, std::uint16_t type, std::span<const std::uint8_t> body,
                        bool last);

}  // namespace handeye::gocator
