#include "handeye/gocator/data_encode.h"

#include "byte_io.h"

#include <cmath>
#include <limits>

namespace handeye::gocator {

using detail::ByteWriter;

namespace {

// Writes size (patched later) and control; returns where the message starts.
std::size_t begin_message(ByteWriter& w, MessageType type, bool last) {
  const std::size_t start = w.size();
  w.u32(0);
  w.u16(static_cast<std::uint16_t>(static_cast<std::uint16_t>(type) | (last ? kLastInGroupFlag : 0)));
  return start;
}

void end_message(ByteWriter& w, std::size_t start) {
  w.patch_u32(start, static_cast<std::uint32_t>(w.size() - start));
}

// The attributes after a profile type's base block (stream step, then arrayed count), as far as
// attr_size reaches; beyond them, attributes of a newer firmware that the decoder must skip.
void write_optional_attributes(ByteWriter& w, const ProfileAttributes& a, std::size_t attr_start, std::size_t base_size,
                               std::uint16_t attr_size) {
  if (attr_size >= base_size + 8) {
    w.s32(a.stream_step.value_or(0));
    w.s32(a.stream_step_id.value_or(0));
  }
  if (attr_size >= base_size + 16) {
    w.s32(a.arrayed_count.value_or(0));
    w.s32(a.arrayed_index.value_or(0));
  }
  while (w.size() - attr_start < attr_size) w.u8(0xA5);
}

// attrSize, then the base attributes of types 5/6 (camera_index at byte 37 only in type 5).
void write_profile_attributes(ByteWriter& w, const ProfileAttributes& a, bool with_camera_index) {
  const std::uint16_t attr_size = a.attr_size < 32 ? 32 : a.attr_size;
  w.u16(attr_size);
  const std::size_t attr_start = w.size();
  w.u32(a.count);
  w.u32(a.width);
  w.u32(a.x_scale_nm);
  w.u32(a.z_scale_nm);
  w.s32(a.x_offset_um);
  w.s32(a.z_offset_um);
  w.u8(a.source);
  w.u32(a.exposure);
  w.u8(with_camera_index ? a.camera_index : 0);
  w.zeros(2);
  write_optional_attributes(w, a, attr_start, 32, attr_size);
}

}  // namespace

void append_stamp_message(std::vector<std::uint8_t>& out, std::uint8_t source, std::span<const Stamp> stamps, bool last,
                          std::uint16_t stamp_size) {
  ByteWriter w(out);
  const std::size_t start = begin_message(w, MessageType::stamp, last);
  if (stamp_size < kStampSize4x) stamp_size = kStampSize4x;
  w.u32(static_cast<std::uint32_t>(stamps.size()));
  w.u16(stamp_size);
  w.u8(source);
  w.u8(0);
  for (const auto& s : stamps) {
    const std::size_t stamp_start = w.size();
    w.u64(s.frame_index);
    w.u64(s.timestamp);
    w.s64(s.encoder);
    w.s64(s.encoder_at_z);
    w.u64(s.status);
    w.u32(s.serial_number);
    w.u32(0);
    w.u64(0);
    if (stamp_size >= kStampSizeWithPtp) w.u64(s.ptp_time.value_or(0));
    while (w.size() - stamp_start < stamp_size) w.u8(0);
  }
  end_message(w, start);
}

void append_uniform_profile_message(std::vector<std::uint8_t>& out, const ProfileAttributes& attributes,
                                    std::span<const std::int16_t> ranges, bool last) {
  ByteWriter w(out);
  const std::size_t start = begin_message(w, MessageType::uniform_profile, last);
  write_profile_attributes(w, attributes, false);
  const std::size_t data = out.size();
  out.resize(data + ranges.size() * 2);
  std::uint8_t* p = out.data() + data;
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    const auto v = static_cast<std::uint16_t>(ranges[i]);
    p[2 * i] = static_cast<std::uint8_t>(v);
    p[2 * i + 1] = static_cast<std::uint8_t>(v >> 8);
  }
  end_message(w, start);
}

void append_point_cloud_message(std::vector<std::uint8_t>& out, const ProfileAttributes& attributes,
                                std::span<const std::array<std::int16_t, 2>> points, bool last) {
  ByteWriter w(out);
  const std::size_t start = begin_message(w, MessageType::profile_point_cloud, last);
  write_profile_attributes(w, attributes, true);
  for (const auto& pt : points) {
    w.u16(static_cast<std::uint16_t>(pt[0]));
    w.u16(static_cast<std::uint16_t>(pt[1]));
  }
  end_message(w, start);
}

void append_profile_intensity_message(std::vector<std::uint8_t>& out, const ProfileAttributes& a,
                                      std::span<const std::uint8_t> intensities, bool last) {
  ByteWriter w(out);
  const std::size_t start = begin_message(w, MessageType::profile_intensity, last);
  const std::uint16_t attr_size = a.attr_size < 24 ? 24 : a.attr_size;
  w.u16(attr_size);
  const std::size_t attr_start = w.size();
  w.u32(a.count);
  w.u32(a.width);
  w.u32(a.x_scale_nm);
  w.s32(a.x_offset_um);
  w.u8(a.source);
  w.u32(a.exposure);
  w.u8(a.camera_index);
  w.zeros(2);
  write_optional_attributes(w, a, attr_start, 24, attr_size);
  w.bytes(intensities);
  end_message(w, start);
}

void append_measurement_message(std::vector<std::uint8_t>& out, std::uint16_t id, std::span<const Measurement> values,
                                bool last) {
  ByteWriter w(out);
  const std::size_t start = begin_message(w, MessageType::measurement, last);
  w.u32(static_cast<std::uint32_t>(values.size()));
  w.zeros(2);
  w.u16(id);
  for (const auto& v : values) {
    w.s32(v.value ? static_cast<std::int32_t>(std::lround(*v.value * 1000.0))
                  : std::numeric_limits<std::int32_t>::min());
    w.u8(static_cast<std::uint8_t>((v.pass ? 1 : 0) | (v.decision_code << 1)));
    w.zeros(3);
  }
  end_message(w, start);
}

void append_health_message(std::vector<std::uint8_t>& out, std::uint8_t source,
                           std::span<const HealthIndicator> indicators, bool last) {
  ByteWriter w(out);
  const std::size_t start = begin_message(w, MessageType::health, last);
  w.u32(static_cast<std::uint32_t>(indicators.size()));
  w.u8(source);
  w.zeros(3);
  for (const auto& i : indicators) {
    w.u32(i.id);
    w.u32(i.instance);
    w.s64(i.value);
  }
  end_message(w, start);
}

void append_raw_message(std::vector<std::uint8_t>& out, std::uint16_t type, std::span<const std::uint8_t> body,
                        bool last) {
  ByteWriter w(out);
  const std::size_t start = w.size();
  w.u32(0);
  w.u16(static_cast<std::uint16_t>((type & kMessageTypeMask) | (last ? kLastInGroupFlag : 0)));
  w.bytes(body);
  end_message(w, start);
}

}  // namespace handeye::gocator
