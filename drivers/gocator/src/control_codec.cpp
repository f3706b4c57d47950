#include "handeye/gocator/control_codec.h"

#include "byte_io.h"

#include <cctype>

namespace handeye::gocator {

using detail::ByteReader;
using detail::ByteWriter;

namespace {

// System info lists the sensors the main one sees; GoSensorInfo_Read takes 56 bytes for each.
constexpr std::size_t kRemoteSensorInfoSize = 56;
constexpr std::uint32_t kKnownStateItems = 11;
// Get System Info V2: the fields of one sensor before the optional names.
constexpr std::uint16_t kSystemInfoV2Base = 52;
constexpr std::size_t kNameSize = 32;

std::vector<std::uint8_t> framed(std::uint16_t id, std::int32_t status, bool with_status,
                                 std::span<const std::uint8_t> payload) {
  std::vector<std::uint8_t> out;
  out.reserve(kReplyHeaderSize + payload.size());
  ByteWriter w(out);
  w.u32(0);
  w.u16(id);
  if (with_status) w.s32(status);
  w.bytes(payload);
  w.patch_u32(0, static_cast<std::uint32_t>(out.size()));
  return out;
}

}  // namespace

std::vector<std::uint8_t> encode_command(CommandId id, std::span<const std::uint8_t> payload) {
  return framed(static_cast<std::uint16_t>(id), 0, false, payload);
}

std::vector<std::uint8_t> encode_ping(std::uint64_t watchdog_us) {
  std::vector<std::uint8_t> payload;
  ByteWriter(payload).u64(watchdog_us);
  return encode_command(CommandId::ping, payload);
}

std::vector<std::uint8_t> encode_read_file(const std::string& name) {
  std::vector<std::uint8_t> payload;
  ByteWriter(payload).text(name, kFileNameSize);
  return encode_command(CommandId::read_file, payload);
}

std::vector<std::uint8_t> encode_write_file(const std::string& name, std::span<const std::uint8_t> bytes) {
  std::vector<std::uint8_t> payload;
  ByteWriter w(payload);
  w.text(name, kFileNameSize);
  w.u32(static_cast<std::uint32_t>(bytes.size()));
  w.bytes(bytes);
  return encode_command(CommandId::write_file, payload);
}

std::vector<std::uint8_t> encode_log_in(std::int32_t user, const std::string& password) {
  std::vector<std::uint8_t> payload;
  ByteWriter w(payload);
  w.s32(user);
  w.text(password, kFileNameSize);
  return encode_command(CommandId::log_in, payload);
}

std::vector<std::uint8_t> encode_legacy_probe() {
  std::vector<std::uint8_t> out;
  ByteWriter w(out);
  w.u32(static_cast<std::uint32_t>(kLegacyProbeSize));
  w.u32(0);
  w.u16(kLegacyProtocolVersionCommand);
  w.u16(0);
  w.u16(0);
  w.u16(0);
  return out;
}

bool is_legacy_probe_reply(std::span<const std::uint8_t> frame) {
  return frame.size() >= 4 && detail::load_u32(frame.data()) == kLegacyProbeReplySize;
}

std::optional<std::uint32_t> control_message_size(std::span<const std::uint8_t> prefix, std::size_t min_size) {
  if (prefix.size() < 4) return std::nullopt;
  const std::uint32_t size = detail::load_u32(prefix.data());
  if (size < min_size) {
    throw DecodeError("control message: size " + std::to_string(size) + " is smaller than the " +
                          std::to_string(min_size) + "-byte header",
                      0);
  }
  if (size > kMaxControlMessageSize) {
    throw DecodeError("control message: size " + std::to_string(size) + " exceeds the limit of " +
                          std::to_string(kMaxControlMessageSize) + " bytes",
                      0);
  }
  return size;
}

Reply parse_reply(std::span<const std::uint8_t> frame) {
  ByteReader r(frame, "control reply");
  const std::uint32_t size = r.u32("size");
  if (size != frame.size()) {
    r.fail("size field says " + std::to_string(size) + " bytes but the frame has " + std::to_string(frame.size()), 0);
  }
  if (size < kReplyHeaderSize) r.fail("size " + std::to_string(size) + " is smaller than the reply header", 0);
  Reply reply;
  reply.id = r.u16("id");
  reply.status = r.s32("status");
  reply.payload = frame.subspan(kReplyHeaderSize);
  return reply;
}

void check_reply(const Reply& reply, CommandId expected) {
  const auto want = static_cast<std::uint16_t>(expected);
  if (reply.id != want) {
    throw ProtocolError("control reply: expected the reply to '" + command_name(want) + "' but got one to '" +
                        command_name(reply.id) + "'");
  }
  if (reply.status != static_cast<std::int32_t>(Status::ok)) {
    throw CommandError(reply.status, "sensor refused '" + command_name(want) + "': " + status_name(reply.status));
  }
}

ProtocolVersion decode_protocol_version(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "protocol version reply", 0);
  ProtocolVersion v;
  v.major = r.u8("major");
  v.minor = r.u8("minor");
  return v;
}

std::string SystemInfo::model() const {
  if (!model_number.empty()) return model_number;
  // GoSDK (GoSensorInfo_FillModelNumber): first token of the part number without its two-digit
  // class prefix, letters dropped: "312340B-3R-R-01-T" -> "2340".
  const std::string token = part_number.substr(0, part_number.find('-'));
  std::string digits;
  for (std::size_t i = 2; i < token.size() && std::isdigit(static_cast<unsigned char>(token[i])); ++i) {
    digits += token[i];
  }
  return digits.empty() ? part_number : digits;
}

std::string SystemInfo::firmware_string() const {
  return std::to_string(firmware[0]) + "." + std::to_string(firmware[1]) + "." + std::to_string(firmware[2]) + "." +
         std::to_string(firmware[3]);
}

SystemInfo decode_system_info(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "system info reply");
  SystemInfo info;
  info.serial_number = r.u32("device id");
  for (auto& b : info.ip) b = r.u8("ip address");
  info.part_number = r.text(32, "model name");
  for (auto& b : info.firmware) b = r.u8("firmware version");
  info.state = r.s32("state");
  info.role = r.s32("role");
  info.buddy_id = r.s32("buddy id");
  const std::size_t count_at = r.position();
  const std::int32_t remote = r.s32("remote sensor count");
  if (remote < 0) r.fail("remote sensor count " + std::to_string(remote) + " is negative", count_at);
  if (static_cast<std::uint64_t>(remote) * kRemoteSensorInfoSize > r.remaining()) {
    r.fail("remote sensor count " + std::to_string(remote) + " needs " +
               std::to_string(static_cast<std::uint64_t>(remote) * kRemoteSensorInfoSize) + " bytes, " +
               std::to_string(r.remaining()) + " left",
           count_at);
  }
  info.remote_sensor_count = static_cast<std::uint32_t>(remote);
  return info;
}

SystemInfo decode_system_info_v2(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "system info v2 reply");
  SystemInfo info;
  info.v2 = true;
  const std::uint16_t local_size = r.u16("local info size");
  if (local_size < kSystemInfoV2Base) {
    r.fail("local info size " + std::to_string(local_size) + " is below the " + std::to_string(kSystemInfoV2Base) +
               " bytes every sensor sends",
           0);
  }
  const std::size_t local_end = r.position() + local_size;
  info.serial_number = r.u32("device id");
  for (auto& b : info.ip) b = r.u8("ip address");
  info.part_number = r.text(kNameSize, "part number");
  for (auto& b : info.firmware) b = r.u8("firmware version");
  info.state = r.s32("state");
  info.role = r.s32("role");
  // GoSensorInfo_ReadV2: both names when there is room for them, the display name alone when
  // exactly 32 bytes follow, nothing otherwise.
  const std::size_t extra = local_size - kSystemInfoV2Base;
  if (extra >= 2 * kNameSize) {
    info.model_number = r.text(kNameSize, "model number");
    info.display_name = r.text(kNameSize, "model display name");
  } else if (extra == kNameSize) {
    info.display_name = r.text(kNameSize, "model display name");
  }
  r.seek(local_end, "end of the local info");
  const std::size_t remote_at = r.position();
  const std::uint32_t remote = r.u32("remote sensor count");
  const std::uint16_t remote_size = r.u16("remote info size");
  if (static_cast<std::uint64_t>(remote) * remote_size > r.remaining()) {
    r.fail("remote sensor count " + std::to_string(remote) + " x " + std::to_string(remote_size) +
               " bytes runs past the end",
           remote_at);
  }
  r.skip(static_cast<std::size_t>(remote) * remote_size, "remote sensor infos");
  info.remote_sensor_count = remote;
  const std::size_t buddy_at = r.position();
  info.buddy_count = r.u32("buddy count");
  const std::uint16_t buddy_size = r.u16("buddy info size");
  if (info.buddy_count > 0 && buddy_size < 8) {
    r.fail("buddy info size " + std::to_string(buddy_size) + " is below the 8 bytes of id and state", buddy_at);
  }
  if (static_cast<std::uint64_t>(info.buddy_count) * buddy_size > r.remaining()) {
    r.fail("buddy count " + std::to_string(info.buddy_count) + " x " + std::to_string(buddy_size) +
               " bytes runs past the end",
           buddy_at);
  }
  if (info.buddy_count > 0) {
    const std::size_t first = r.position();
    info.buddy_id = static_cast<std::int32_t>(r.u32("buddy id"));
    r.seek(first, "buddy infos");
  }
  return info;
}

SensorStates decode_states(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "states reply");
  SensorStates s;
  s.item_count = r.u32("item count");
  if (s.item_count < kKnownStateItems) {
    r.fail("item count " + std::to_string(s.item_count) + " is below the 11 items every firmware sends", 0);
  }
  s.sensor_state = r.s32("sensor state");
  s.login_type = r.s32("login type");
  s.alignment_reference = r.s32("alignment reference");
  s.alignment_state = r.s32("alignment state");
  s.recording_enabled = r.s32("recording enabled");
  s.playback_source = r.s32("playback source");
  s.uptime_s = r.u32("uptime s");
  s.uptime_us = r.u32("uptime us");
  s.playback_position = r.u32("playback position");
  s.playback_count = r.u32("playback count");
  s.auto_start_enabled = r.u32("auto start") != 0;
  // Items 12-17 only when the count includes them, as GoControl_GetStates reads them.
  std::uint32_t* optional_items[] = {&s.accelerator, &s.voltage,  &s.cable_length,
                                     &s.quick_edit,  &s.security, &s.branding};
  static constexpr const char* names[] = {"accelerator", "voltage",  "cable length",
                                          "quick edit",  "security", "branding"};
  for (std::uint32_t i = 0; i < 6 && kKnownStateItems + i < s.item_count; ++i) *optional_items[i] = r.u32(names[i]);
  return s;
}

std::uint64_t decode_time_stamp(std::span<const std::uint8_t> payload) {
  return ByteReader(payload, "time stamp reply").u64("time stamp");
}

std::vector<std::uint8_t> decode_read_file(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "read file reply");
  const std::uint32_t length = r.u32("file length");
  const auto bytes = r.bytes(length, "file contents");
  return {bytes.begin(), bytes.end()};
}

LoadedJob decode_loaded_job(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "loaded job reply");
  LoadedJob job;
  job.name = r.text(kFileNameSize, "job name");
  job.modified = r.u8("modified") != 0;
  return job;
}

std::int64_t decode_encoder(std::span<const std::uint8_t> payload) {
  return ByteReader(payload, "encoder reply").s64("encoder");
}

std::vector<std::string> decode_file_list(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "file list reply");
  const std::uint32_t count = r.u32("file count");
  if (static_cast<std::uint64_t>(count) * kFileNameSize > r.remaining()) {
    r.fail("file count " + std::to_string(count) + " needs " + std::to_string(std::uint64_t{count} * kFileNameSize) +
               " bytes, " + std::to_string(r.remaining()) + " left",
           0);
  }
  std::vector<std::string> names;
  names.reserve(count);
  for (std::uint32_t i = 0; i < count; ++i) names.push_back(r.text(kFileNameSize, "file name"));
  return names;
}

std::vector<std::uint8_t> encode_reply(std::uint16_t id, std::int32_t status, std::span<const std::uint8_t> payload) {
  return framed(id, status, true, payload);
}

std::vector<std::uint8_t> encode_protocol_version_payload(ProtocolVersion version) {
  return {version.major, version.minor};
}

std::vector<std::uint8_t> encode_system_info_payload(const SystemInfo& info) {
  std::vector<std::uint8_t> out;
  ByteWriter w(out);
  w.u32(info.serial_number);
  for (auto b : info.ip) w.u8(b);
  w.text(info.part_number, 32);
  for (auto b : info.firmware) w.u8(b);
  w.s32(info.state);
  w.s32(info.role);
  w.s32(info.buddy_id);
  w.s32(0);  // no remote sensors
  return out;
}

std::vector<std::uint8_t> encode_system_info_v2_payload(const SystemInfo& info) {
  std::vector<std::uint8_t> out;
  ByteWriter w(out);
  w.u16(static_cast<std::uint16_t>(kSystemInfoV2Base + 2 * kNameSize));
  w.u32(info.serial_number);
  for (auto b : info.ip) w.u8(b);
  w.text(info.part_number, kNameSize);
  for (auto b : info.firmware) w.u8(b);
  w.s32(info.state);
  w.s32(info.role);
  w.text(info.model_number, kNameSize);
  w.text(info.display_name, kNameSize);
  w.u32(0);  // no remote sensors
  w.u16(kSystemInfoV2Base + 8);
  w.u32(0);  // no buddies
  w.u16(8);
  return out;
}

std::vector<std::uint8_t> encode_file_list_payload(const std::vector<std::string>& names) {
  std::vector<std::uint8_t> out;
  ByteWriter w(out);
  w.u32(static_cast<std::uint32_t>(names.size()));
  for (const auto& n : names) w.text(n, kFileNameSize);
  return out;
}

std::vector<std::uint8_t> encode_states_payload(const SensorStates& s) {
  std::vector<std::uint8_t> out;
  ByteWriter w(out);
  w.u32(s.item_count < kKnownStateItems ? kKnownStateItems : s.item_count);
  w.s32(s.sensor_state);
  w.s32(s.login_type);
  w.s32(s.alignment_reference);
  w.s32(s.alignment_state);
  w.s32(s.recording_enabled);
  w.s32(s.playback_source);
  w.u32(s.uptime_s);
  w.u32(s.uptime_us);
  w.u32(s.playback_position);
  w.u32(s.playback_count);
  w.u32(s.auto_start_enabled ? 1 : 0);
  const std::uint32_t optional_items[] = {s.accelerator, s.voltage,  s.cable_length,
                                          s.quick_edit,  s.security, s.branding};
  for (std::uint32_t i = kKnownStateItems; i < s.item_count; ++i) {
    w.u32(i - kKnownStateItems < 6 ? optional_items[i - kKnownStateItems] : 0);
  }
  return out;
}

Command parse_command(std::span<const std::uint8_t> frame) {
  ByteReader r(frame, "control command");
  const std::uint32_t size = r.u32("size");
  if (size != frame.size()) {
    r.fail("size field says " + std::to_string(size) + " bytes but the frame has " + std::to_string(frame.size()), 0);
  }
  Command c;
  c.id = r.u16("id");
  c.payload = frame.subspan(kCommandHeaderSize);
  return c;
}

std::string decode_file_name(std::span<const std::uint8_t> payload) {
  return ByteReader(payload, "file name").text(kFileNameSize, "file name");
}

LogIn decode_log_in(std::span<const std::uint8_t> payload) {
  ByteReader r(payload, "log in command");
  LogIn l;
  l.user = r.s32("user");
  l.password = r.text(kFileNameSize, "password");
  return l;
}

}  // namespace handeye::gocator
