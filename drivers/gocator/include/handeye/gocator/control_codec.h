#pragma once
// Control channel (port 3190) codec: bytes in, structs out. Pure (no sockets, no Asio).
//   command: size u32 (whole message, itself included) | id u16 | payload
//   reply:   size u32 | id u16 (the command's) | status s32 | payload
// Replies may be longer than this driver knows (newer firmware appends fields): decoders read
// the fields they know and ignore the rest, but never read past `size`.
#include "handeye/gocator/decode_error.h"
#include "handeye/gocator/wire.h"

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace handeye::gocator {

inline constexpr std::size_t kCommandHeaderSize = 6;  // size + id
inline constexpr std::size_t kReplyHeaderSize = 10;   // size + id + status
// Larger replies are treated as garbage (a job file or a backup is far smaller).
inline constexpr std::uint32_t kMaxControlMessageSize = 64u << 20;
inline constexpr std::size_t kFileNameSize = 64;  // char[64] names, NUL padded

// --- commands -------------------------------------------------------------------------------
std::vector<std::uint8_t> encode_command(CommandId id, std::span<const std::uint8_t> payload = {});
// Ping with the sensor-side watchdog in microseconds (0 = none).
std::vector<std::uint8_t> encode_ping(std::uint64_t watchdog_us);
std::vector<std::uint8_t> encode_read_file(const std::string& name);
std::vector<std::uint8_t> encode_write_file(const std::string& name, std::span<const std::uint8_t> bytes);
// Log in (GoControl_Login): user s32 (GoUser: 0 none, 1 admin, 2 technician), password char[64].
std::vector<std::uint8_t> encode_log_in(std::int32_t user, const std::string& password);
// The 16 bytes of GoSDK's legacy probe: size 16, u32 0, u16 0x1100, three u16 0.
std::vector<std::uint8_t> encode_legacy_probe();
// True when `frame` (a whole reply, size field included) is firmware 3.x's answer to the legacy
// probe: GoSDK decides by the size alone (40 bytes).
bool is_legacy_probe_reply(std::span<const std::uint8_t> frame);

// --- replies --------------------------------------------------------------------------------
// Length of the whole message whose first bytes are `prefix`, or nullopt while fewer than 4 bytes
// are there. Throws DecodeError for a size below `min_size` (the reply header; the command
// header on the sensor side) or above the limit.
std::optional<std::uint32_t> control_message_size(std::span<const std::uint8_t> prefix,
                                                  std::size_t min_size = kReplyHeaderSize);

struct Reply {
  std::uint16_t id = 0;
  std::int32_t status = 0;
  std::span<const std::uint8_t> payload;  // views the frame passed to parse_reply
};
// `frame` is one whole message (size field included). Throws DecodeError when malformed.
Reply parse_reply(std::span<const std::uint8_t> frame);
// Throws ProtocolError when the reply answers another command, CommandError when it refuses.
void check_reply(const Reply& reply, CommandId expected);

struct ProtocolVersion {
  std::uint8_t major = 0;
  std::uint8_t minor = 0;
};
ProtocolVersion decode_protocol_version(std::span<const std::uint8_t> payload);

struct SystemInfo {
  std::uint32_t serial_number = 0;         // the "device id" is the serial number
  std::array<std::uint8_t, 4> ip{};        // a.b.c.d in this order
  std::string part_number;                 // char[32], e.g. "2340A-3R-R-01-T"
  std::array<std::uint8_t, 4> firmware{};  // major.minor.release.build
  std::int32_t state = 0;                  // -1 conflict, 0 ready, 1 running
  std::int32_t role = 0;                   // 0 main, 1 buddy
  std::int32_t buddy_id = 0;
  std::uint32_t remote_sensor_count = 0;
  // Get System Info V2 only: model number and display name (empty from 0x4002 and from early
  // 5.3 firmware), and the buddy list.
  std::string model_number;
  std::string display_name;
  std::uint32_t buddy_count = 0;
  bool v2 = false;                      // decoded from Get System Info V2
  std::string model() const;            // the model number, else derived from the part number
  std::string firmware_string() const;  // "4.8.2.93"
};
SystemInfo decode_system_info(std::span<const std::uint8_t> payload);
// Get System Info V2 (GoControl_GetSensorInfoV2): localInfoSize u16, local info (id u32, ip[4],
// part number char[32], firmware u8[4], state s32, role s32 = 52 bytes, then model number
// char[32] and display name char[32] when localInfoSize allows, the rest skipped), remote count
// u32, remoteInfoSize u16, remote entries, buddy count u32, buddyInfoSize u16, buddy entries
// {id u32, state s32, ...}.
SystemInfo decode_system_info_v2(std::span<const std::uint8_t> payload);

struct SensorStates {
  std::int32_t sensor_state = 0;  // -1 conflict, 0 ready, 1 running
  std::int32_t login_type = 0;
  std::int32_t alignment_reference = 0;
  std::int32_t alignment_state = 0;
  std::int32_t recording_enabled = 0;
  std::int32_t playback_source = 0;
  std::uint32_t uptime_s = 0;
  std::uint32_t uptime_us = 0;
  std::uint32_t playback_position = 0;
  std::uint32_t playback_count = 0;
  bool auto_start_enabled = false;
  // Optional items 12-17 (GoControl_GetStates reads each only when the count includes it).
  std::uint32_t accelerator = 0;   // 12
  std::uint32_t voltage = 0;       // 13
  std::uint32_t cable_length = 0;  // 14
  std::uint32_t quick_edit = 0;    // 15
  std::uint32_t security = 0;      // 16: 0 none, 1 basic (only logged-in users may work)
  std::uint32_t branding = 0;      // 17
  std::uint32_t item_count = 0;    // as sent
  bool running() const { return sensor_state == 1; }
  bool aligned() const { return alignment_state == 1; }      // points in system coordinates
  bool in_playback() const { return playback_source != 0; }  // streams recorded frames
  bool needs_log_in() const { return security != 0 && login_type == 0; }
};
inline constexpr std::uint32_t kStateItemsV6 = 17;
SensorStates decode_states(std::span<const std::uint8_t> payload);

std::uint64_t decode_time_stamp(std::span<const std::uint8_t> payload);
std::vector<std::uint8_t> decode_read_file(std::span<const std::uint8_t> payload);

struct LoadedJob {
  std::string name;
  bool modified = false;
};
LoadedJob decode_loaded_job(std::span<const std::uint8_t> payload);
std::int64_t decode_encoder(std::span<const std::uint8_t> payload);  // Get Encoder: s64
// Get File List: count u32, then count names char[64].
std::vector<std::string> decode_file_list(std::span<const std::uint8_t> payload);

// --- the sensor side (used by the mock sensor; also documents the layouts) ------------------
std::vector<std::uint8_t> encode_reply(std::uint16_t id, std::int32_t status,
                                       std::span<const std::uint8_t> payload = {});
std::vector<std::uint8_t> encode_protocol_version_payload(ProtocolVersion version);
std::vector<std::uint8_t> encode_system_info_payload(const SystemInfo& info);
std::vector<std::uint8_t> encode_system_info_v2_payload(const SystemInfo& info);
std::vector<std::uint8_t> encode_states_payload(const SensorStates& states);
std::vector<std::uint8_t> encode_file_list_payload(const std::vector<std::string>& names);
struct Command {
  std::uint16_t id = 0;
  std::span<const std::uint8_t> payload;
};
Command parse_command(std::span<const std::uint8_t> frame);
// Payloads of commands, as the sensor reads them.
std::string decode_file_name(std::span<const std::uint8_t> payload);  // read file, file list filter
struct LogIn {
  std::int32_t user = 0;
  std::string password;
};
LogIn decode_log_in(std::span<const std::uint8_t> payload);

}  // namespace handeye::gocator
