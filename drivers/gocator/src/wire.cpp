#include "handeye/gocator/wire.h"

#include <cstdio>

namespace handeye::gocator {

std::string command_name(std::uint16_t id) {
  switch (static_cast<CommandId>(id)) {
    case CommandId::stop:
      return "stop";
    case CommandId::write_file:
      return "write file";
    case CommandId::read_file:
      return "read file";
    case CommandId::get_time_stamp:
      return "get time stamp";
    case CommandId::start:
      return "start";
    case CommandId::ping:
      return "ping";
    case CommandId::get_file_list:
      return "get file list";
    case CommandId::get_encoder:
      return "get encoder";
    case CommandId::get_system_info:
      return "get system info";
    case CommandId::log_in:
      return "log in";
    case CommandId::get_system_info_v2:
      return "get system info v2";
    case CommandId::trigger:
      return "trigger";
    case CommandId::get_protocol_version:
      return "get protocol version";
    case CommandId::get_loaded_job:
      return "get loaded job";
    case CommandId::get_states:
      return "get states";
    case CommandId::set_date_time:
      return "set date/time";
    case CommandId::continue_reply:
      return "continue";
  }
  char buffer[16];
  std::snprintf(buffer, sizeof buffer, "0x%04X", static_cast<unsigned>(id));
  return buffer;
}

std::string status_name(std::int32_t status) {
  const char* name = nullptr;
  switch (static_cast<Status>(status)) {
    case Status::ok:
      name = "ok";
      break;
    case Status::error:
      name = "failed";
      break;
    case Status::invalid_state:
      name = "invalid state";
      break;
    case Status::not_found:
      name = "item not found";
      break;
    case Status::invalid_command:
      name = "invalid command";
      break;
    case Status::invalid_parameter:
      name = "invalid parameter";
      break;
    case Status::not_supported:
      name = "not supported";
      break;
    case Status::out_of_memory:
      name = "out of memory";
      break;
    case Status::timeout:
      name = "timeout";
      break;
    case Status::incomplete:
      name = "incomplete (buffer empty)";
      break;
    case Status::stream_error:
      name = "stream error";
      break;
    case Status::closed:
      name = "closed";
      break;
    case Status::incompatible_version:
      name = "incompatible version";
      break;
    case Status::aborted:
      name = "aborted";
      break;
    case Status::already_exists:
      name = "already exists";
      break;
    case Status::network_error:
      name = "network error";
      break;
    case Status::busy:
      name = "busy";
      break;
    case Status::conflict:
      name = "conflict";
      break;
    case Status::authentication:
      name = "not logged in / not authorised";
      break;
  }
  if (name == nullptr) return "status " + std::to_string(status);
  return std::string(name) + " (" + std::to_string(status) + ")";
}

}  // namespace handeye::gocator
