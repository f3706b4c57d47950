#pragma once
// The live job (`_live.cfg`, read with the file-read command): the few settings that decide
// whether a sensor streams what handeye needs. Pure: XML text in, settings out; no sockets.
//
// GoSDK reads the same file at connect (GoSensor_ReadConfig): root `Configuration` with
// `version` 101, scan mode in `Setup/ScanMode` (GO_MODE_*: 0 video, 1 range, 2 profile,
// 3 surface), trigger in `Setup/Trigger/Source` (GO_TRIGGER_SOURCE_*: 0 time, 1 encoder,
// 2 input, 3 software) and `Setup/Trigger/FrameRate`, Ethernet output in `Output/Ethernet`:
// `Protocol` (GO_ETHERNET_PROTOCOL_*: 0 Gocator, 1 Modbus, 2 EtherNet/IP, 3 ASCII, 4 Profinet)
// and per data kind a comma-separated list of selected source ids (`Profiles`, `Surfaces`, ...;
// empty: none selected), GoEthernet_Read.
#include "handeye/gocator/data_codec.h"
#include "handeye/gocator/wire.h"

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace handeye::gocator {

inline constexpr const char* kLiveConfigFile = "_live.cfg";     // GO_SENSOR_LIVE_CONFIG_NAME
inline constexpr const char* kLiveTransformFile = "_live.tfm";  // GO_SENSOR_LIVE_TRANSFORM_NAME
inline constexpr int kConfigSchemaVersion = 101;                // GO_SENSOR_CONFIG_SCHEMA_VERSION
inline constexpr int kTransformSchemaVersion = 100;             // GO_SENSOR_TRANSFORM_SCHEMA_VERSION

enum class ScanMode : int { video = 0, range = 1, profile = 2, surface = 3 };
enum class TriggerSource : int { time = 0, encoder = 1, input = 2, software = 3 };
enum class EthernetProtocol : int { gocator = 0, modbus = 1, ethernet_ip = 2, ascii = 3, profinet = 4 };

struct JobConfig {
  std::optional<int> version;                  // root attribute
  std::optional<int> scan_mode;                // Setup/ScanMode
  std::optional<int> trigger_source;           // Setup/Trigger/Source
  std::optional<double> frame_rate_hz;         // Setup/Trigger/FrameRate
  std::optional<int> ethernet_protocol;        // Output/Ethernet/Protocol
  std::vector<std::uint32_t> profile_outputs;  // Output/Ethernet/Profiles
  std::vector<std::uint32_t> surface_outputs;  // Output/Ethernet/Surfaces
  // How wide its profiles are (GoSetup_ReadConfig, GoSetupNode_ReadConfig): with uniform spacing
  // the sensor resamples every profile onto XSpacingCount points; without, a profile has at most
  // one point per column of the camera's window. Per Setup/Devices/Device; the largest is kept.
  std::optional<int> uniform_spacing;            // Setup/UniformSpacingEnabled
  std::optional<std::uint32_t> x_spacing_count;  // Setup/Devices/Device/XSpacingCount
  std::optional<std::uint32_t> camera_width;     // Setup/Devices/Device/FrontCamera/Width
};

// Throws DecodeError for text that is not well-formed XML (of the subset a sensor writes) or
// a field that is not a number. Missing fields stay empty.
JobConfig parse_job_config(std::string_view xml);

// What makes the job unusable for profile capture, each with what to change (empty: usable).
// The trigger must be Time (free running) or Software; Encoder and Input never fire while the
// robot holds a pose.
std::vector<std::string> job_problems(const JobConfig& job);
// Why the job's trigger does not suit a capture in `mode` (empty when it does, or is unknown).
std::optional<std::string> trigger_mismatch(const JobConfig& job, TriggerMode mode);

// What the data channel may carry under this job: profiles at most its width plus a margin
// (kJobWidthMarginDivisor), messages at most what such profiles make with the largest header a
// message can announce. The global caps (DataLimits{}) when the job does not say its width.
DataLimits job_data_limits(const JobConfig& job);
// The margin over the job's width is width / this (rounded up): 1280 points allow 1440.
inline constexpr std::uint32_t kJobWidthMarginDivisor = 8;
// size u32, control u16, attrSize u16 and the attributes a u16 attrSize can announce.
inline constexpr std::uint32_t kMaxMessageHeaderSize = 8 + 0xFFFF;

// "Ethernet output: protocol Gocator, Profiles none, Surfaces 0; scan mode Surface" (for errors).
std::string describe_job_output(const JobConfig& job);

const char* scan_mode_name(int mode);
const char* trigger_source_name(int source);
const char* ethernet_protocol_name(int protocol);

// The sensor side (the mock): a `_live.cfg` with these settings, and a `_live.tfm` with an
// identity transformation.
std::string encode_job_config(const JobConfig& job);
std::string encode_live_transform();

}  // namespace handeye::gocator
