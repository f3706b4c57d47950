// Fuzzes the control channel: reply framing, status/id checks and every reply payload decoder.
// The input is a stream of replies as they would arrive on port 3190.
#include "handeye/gocator/control_codec.h"

#include <cstdint>
#include <cstdlib>
#include <span>

namespace go = handeye::gocator;

namespace {

constexpr go::CommandId kCommands[] = {go::CommandId::get_protocol_version,
                                       go::CommandId::get_system_info,
                                       go::CommandId::get_states,
                                       go::CommandId::start,
                                       go::CommandId::stop,
                                       go::CommandId::trigger,
                                       go::CommandId::get_time_stamp,
                                       go::CommandId::ping,
                                       go::CommandId::read_file,
                                       go::CommandId::write_file,
                                       go::CommandId::get_loaded_job};

void decode_payload(std::span<const std::uint8_t> payload) {
  try {
    go::decode_protocol_version(payload);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    const auto info = go::decode_system_info(payload);
    (void)info.model();
    (void)info.firmware_string();
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_states(payload);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_time_stamp(payload);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    const auto file = go::decode_read_file(payload);
    if (file.size() > payload.size()) std::abort();
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_loaded_job(payload);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    const auto info = go::decode_system_info_v2(payload);
    (void)info.model();
  } catch (const handeye::ProtocolError&) {
  }
  try {
    const auto names = go::decode_file_list(payload);
    if (names.size() * go::kFileNameSize > payload.size()) std::abort();
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_encoder(payload);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_file_name(payload);
  } catch (const handeye::ProtocolError&) {
  }
  try {
    go::decode_log_in(payload);
  } catch (const handeye::ProtocolError&) {
  }
  (void)go::is_legacy_probe_reply(payload);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::span<const std::uint8_t> rest(data, size);
  while (!rest.empty()) {
    std::uint32_t length = 0;
    try {
      const auto known = go::control_message_size(rest);
      if (!known || *known > rest.size()) break;  // incomplete: the client would wait for more
      length = *known;
    } catch (const handeye::ProtocolError&) {
      break;  // the client drops the link here
    }
    const auto frame = rest.first(length);
    try {
      const auto reply = go::parse_reply(frame);
      if (reply.payload.size() + go::kReplyHeaderSize != frame.size()) std::abort();
      for (auto id : kCommands) {
        try {
          go::check_reply(reply, id);
        } catch (const handeye::ProtocolError&) {
        } catch (const handeye::CommandError&) {
        }
      }
      decode_payload(reply.payload);
    } catch (const handeye::ProtocolError&) {
    }
    try {
      go::parse_command(frame);
    } catch (const handeye::ProtocolError&) {
    }
    rest = rest.subspan(length);
  }
  decode_payload(std::span<const std::uint8_t>(data, size));
  return 0;
}
