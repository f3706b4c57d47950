#pragma once
// Numbers of the Gocator Ethernet protocol (firmware 4.x-6.x, GoSDK 6 "protocol 101"). Checked
// against the GoSDK sources; docs/gocator-driver.md cites the file for each. Little-endian.
#include <cstddef>
#include <cstdint>
#include <string>

namespace handeye::gocator {

inline constexpr std::uint16_t kDefaultControlPort = 3190;
inline constexpr std::uint16_t kDefaultUpgradePort = 3192;
inline constexpr std::uint16_t kDefaultHealthPort = 3194;
inline constexpr std::uint16_t kDefaultDataPort = 3196;

// GoSDK 6 checks the major number only; 101 is what its protocol version string starts with.
inline constexpr std::uint8_t kExpectedProtocolMajor = 101;

// Control channel command ids (GoControl.x.h).
enum class CommandId : std::uint16_t {
  stop = 0x1001,
  write_file = 0x1006,
  read_file = 0x1007,
  get_time_stamp = 0x100A,
  start = 0x100D,
  ping = 0x100E,
  get_file_list = 0x101A,
  get_encoder = 0x101C,
  get_system_info = 0x4002,  // deprecated from firmware 5.x; GoSDK uses it below protocol 101.9
  log_in = 0x4003,
  get_system_info_v2 = 0x4010,
  trigger = 0x4510,
  get_protocol_version = 0x4511,
  get_loaded_job = 0x4512,
  get_states = 0x4525,
  set_date_time = 0x4610,
  continue_reply = 0x5000,  // id of the follow-up replies of progressive commands
};

// GoSDK asks for Get System Info V2 from this protocol version on (GoSensor_ReadInfo).
inline constexpr std::uint8_t kSystemInfoV2Minor = 9;

// The legacy probe (GoControl_DetectProtocolVersion): a 16-byte command in firmware 3.x's 64-bit
// framing, id 0x1100. Firmware 3.x answers with 40 bytes; later firmware reads the probe as a
// command with id 0 and answers with an ordinary (refusing) reply.
inline constexpr std::uint16_t kLegacyProtocolVersionCommand = 0x1100;
inline constexpr std::size_t kLegacyProbeSize = 16;
inline constexpr std::uint32_t kLegacyProbeReplySize = 40;

// What the job's trigger and the capture have to agree on: free running (time trigger) or one
// frame per software trigger.
enum class TriggerMode { free, software };

// Human name of a command id ("start", "0x1234" when unknown) for error messages.
std::string command_name(std::uint16_t id);

// Reply status codes (kApi kStatus). 1 is success; everything else is a refusal.
enum class Status : std::int32_t {
  ok = 1,
  error = 0,
  invalid_state = -1000,
  not_found = -999,
  invalid_command = -998,
  invalid_parameter = -997,
  not_supported = -996,
  out_of_memory = -994,
  timeout = -993,
  incomplete = -992,
  stream_error = -991,
  closed = -990,
  incompatible_version = -989,
  aborted = -988,
  already_exists = -987,
  network_error = -986,
  busy = -981,
  conflict = -980,
  authentication = -2001,  // GO_ERROR_AUTHENTICATION (GoSdkDef.h): the user lacks the privileges
};

// "invalid state (-1000)" and the like; unknown codes print as "status N".
std::string status_name(std::int32_t status);

// Data and health channel message types (GO_COMPACT_MESSAGE_*, GoSdkDef.x.h). These are the wire
// numbers; GoSDK's public GO_DATA_MESSAGE_TYPE_* enum uses other values and is never on the wire.
enum class MessageType : std::uint16_t {
  health = 0,
  stamp = 1,
  video = 2,
  range = 3,
  range_intensity = 4,
  profile_point_cloud = 5,
  uniform_profile = 6,
  profile_intensity = 7,
  uniform_surface = 8,
  surface_intensity = 9,
  measurement = 10,
  operation_result = 11,
  exposure_calibration_result = 12,
  partial_resampled_profile = 13,
  partial_profile = 19,
  section = 20,
  section_intensity = 21,
  surface_point_cloud = 28,
};

// Control field of a data message: low 15 bits type, bit 15 "last message of the data set".
inline constexpr std::uint16_t kLastInGroupFlag = 0x8000;
inline constexpr std::uint16_t kMessageTypeMask = 0x7FFF;

// A range (or x) of -32768 means "no point here" (k16S_NULL).
inline constexpr std::int16_t kInvalidRange = -32768;

// Health indicator ids (GoHealth.h).
namespace health_id {
inline constexpr std::uint32_t laser_safety = 1010;
inline constexpr std::uint32_t internal_temperature = 2002;
inline constexpr std::uint32_t uptime = 2017;
inline constexpr std::uint32_t camera_trigger_drops = 2201;
inline constexpr std::uint32_t sensor_state = 20000;
inline constexpr std::uint32_t speed = 20001;
inline constexpr std::uint32_t max_speed = 20002;
inline constexpr std::uint32_t processing_drops = 21000;
inline constexpr std::uint32_t ethernet_rate = 21004;
inline constexpr std::uint32_t ethernet_drops = 21005;
inline constexpr std::uint32_t trigger_drops = 21010;
}  // namespace health_id

}  // namespace handeye::gocator
