// Control channel codec. Fixtures are bytes written by hand from the tables of
// the protocol tables of docs/gocator-driver.md (checked against GoSDK's GoControl.c), not produced by the
// encoder under test.
#include "handeye/gocator/control_codec.h"

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

namespace go = handeye::gocator;
using Bytes = std::vector<std::uint8_t>;

namespace {

// Little helpers to write fixtures field by field (independent of the codec's writer).
void le32(Bytes& b, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}
void text(Bytes& b, const std::string& s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i) b.push_back(i < s.size() ? static_cast<std::uint8_t>(s[i]) : 0);
}
Bytes reply_frame(std::uint16_t id, std::int32_t status, const Bytes& payload) {
  Bytes b;
  le32(b, static_cast<std::uint32_t>(10 + payload.size()));
  b.push_back(static_cast<std::uint8_t>(id));
  b.push_back(static_cast<std::uint8_t>(id >> 8));
  le32(b, static_cast<std::uint32_t>(status));
  b.insert(b.end(), payload.begin(), payload.end());
  return b;
}

}  // namespace

TEST(GocatorControlCodec, CommandsMatchTheWireTables) {
  EXPECT_EQ(go::encode_command(go::CommandId::start), (Bytes{0x06, 0, 0, 0, 0x0D, 0x10}));
  EXPECT_EQ(go::encode_command(go::CommandId::stop), (Bytes{0x06, 0, 0, 0, 0x01, 0x10}));
  EXPECT_EQ(go::encode_command(go::CommandId::trigger), (Bytes{0x06, 0, 0, 0, 0x10, 0x45}));
  EXPECT_EQ(go::encode_command(go::CommandId::get_protocol_version), (Bytes{0x06, 0, 0, 0, 0x11, 0x45}));
  EXPECT_EQ(go::encode_command(go::CommandId::get_system_info), (Bytes{0x06, 0, 0, 0, 0x02, 0x40}));
  EXPECT_EQ(go::encode_command(go::CommandId::get_states), (Bytes{0x06, 0, 0, 0, 0x25, 0x45}));
  EXPECT_EQ(go::encode_command(go::CommandId::get_time_stamp), (Bytes{0x06, 0, 0, 0, 0x0A, 0x10}));
  EXPECT_EQ(go::encode_command(go::CommandId::get_loaded_job), (Bytes{0x06, 0, 0, 0, 0x12, 0x45}));
  // Ping carries the watchdog in microseconds, u64.
  EXPECT_EQ(go::encode_ping(5000000), (Bytes{0x0E, 0, 0, 0, 0x0E, 0x10, 0x40, 0x4B, 0x4C, 0x00, 0, 0, 0, 0}));
}

TEST(GocatorControlCodec, FileCommandsUseSixtyFourByteNames) {
  const auto read = go::encode_read_file("_live.job");
  ASSERT_EQ(read.size(), 6u + 64u);
  EXPECT_EQ(read[0], 70);
  EXPECT_EQ(read[4], 0x07);
  EXPECT_EQ(read[5], 0x10);
  EXPECT_EQ(std::string(read.begin() + 6, read.begin() + 15), "_live.job");
  EXPECT_EQ(read[15], 0);
  EXPECT_EQ(read.back(), 0);

  const Bytes content{'<', 'x', '/', '>'};
  const auto write = go::encode_write_file("a.cfg", content);
  ASSERT_EQ(write.size(), 6u + 64u + 4u + 4u);
  EXPECT_EQ(write[4], 0x06);
  EXPECT_EQ(write[6 + 64], 4);  // length u32 after the name
  EXPECT_EQ(write.back(), '>');
}

TEST(GocatorControlCodec, ProtocolVersionReply) {
  // size 12 | id 0x4511 | status 1 | major 101 | minor 11
  const Bytes frame{0x0C, 0, 0, 0, 0x11, 0x45, 0x01, 0, 0, 0, 0x65, 0x0B};
  ASSERT_EQ(go::control_message_size(frame), 12u);
  const auto reply = go::parse_reply(frame);
  EXPECT_NO_THROW(go::check_reply(reply, go::CommandId::get_protocol_version));
  const auto v = go::decode_protocol_version(reply.payload);
  EXPECT_EQ(v.major, 101);
  EXPECT_EQ(v.minor, 11);
}

TEST(GocatorControlCodec, LongerRepliesAreReadUpToWhatIsKnown) {
  // Newer firmware appends fields: the decoder takes what it knows and ignores the rest.
  const Bytes frame{0x10, 0, 0, 0, 0x11, 0x45, 0x01, 0, 0, 0, 0x65, 0x0B, 0xAA, 0xBB, 0xCC, 0xDD};
  const auto v = go::decode_protocol_version(go::parse_reply(frame).payload);
  EXPECT_EQ(v.major, 101);
}

TEST(GocatorControlCodec, SystemInfoReply) {
  Bytes p;
  le32(p, 40123);                                // device id (serial number)
  p.insert(p.end(), {192, 168, 1, 10});          // ip a.b.c.d
  text(p, "312340B-3R-R-01-T", 32);              // model (part number)
  p.insert(p.end(), {4, 8, 2, 93});              // firmware
  le32(p, 1);                                    // state: running
  le32(p, 0);                                    // role: main
  le32(p, 0);                                    // buddy id
  le32(p, 0);                                    // remote sensors
  const auto frame = reply_frame(0x4002, 1, p);  // the reply views this frame
  const auto info = go::decode_system_info(go::parse_reply(frame).payload);
  EXPECT_EQ(info.serial_number, 40123u);
  EXPECT_EQ(info.ip, (std::array<std::uint8_t, 4>{192, 168, 1, 10}));
  EXPECT_EQ(info.part_number, "312340B-3R-R-01-T");
  EXPECT_EQ(info.model(), "2340");
  EXPECT_EQ(info.firmware_string(), "4.8.2.93");
  EXPECT_EQ(info.state, 1);
}

TEST(GocatorControlCodec, SystemInfoWithARemoteListCutShortIsAnError) {
  Bytes p;
  le32(p, 1);
  p.insert(p.end(), {1, 2, 3, 4});
  text(p, "2340", 32);
  p.insert(p.end(), {4, 8, 2, 93});
  le32(p, 0);
  le32(p, 0);
  le32(p, 0);
  le32(p, 3);  // three remote sensors announced, none follows
  EXPECT_THROW(go::decode_system_info(p), go::DecodeError);
}

TEST(GocatorControlCodec, StatesReplyWithMoreItemsThanKnown) {
  Bytes p;
  le32(p, 13);  // item count: 11 known + 2 newer
  const std::int32_t values[13] = {1, 0, 0, 1, 0, 0, 3600, 250000, 0, 0, 1, 7, 8};
  for (auto v : values) le32(p, static_cast<std::uint32_t>(v));
  const auto frame = reply_frame(0x4525, 1, p);
  const auto s = go::decode_states(go::parse_reply(frame).payload);
  EXPECT_TRUE(s.running());
  EXPECT_EQ(s.alignment_state, 1);
  EXPECT_EQ(s.uptime_s, 3600u);
  EXPECT_EQ(s.uptime_us, 250000u);
  EXPECT_TRUE(s.auto_start_enabled);
  EXPECT_EQ(s.item_count, 13u);
}

TEST(GocatorControlCodec, StatesReplyWithTooFewItems) {
  Bytes p;
  le32(p, 4);
  for (int i = 0; i < 4; ++i) le32(p, 0);
  EXPECT_THROW(go::decode_states(p), go::DecodeError);
}

TEST(GocatorControlCodec, RefusalBecomesACommandErrorWithTheStatusName) {
  const auto frame = reply_frame(0x100D, -1000, {});
  const auto reply = go::parse_reply(frame);
  try {
    go::check_reply(reply, go::CommandId::start);
    FAIL() << "no error";
  } catch (const handeye::CommandError& e) {
    EXPECT_EQ(e.code(), -1000);
    EXPECT_NE(std::string(e.what()).find("start"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("invalid state"), std::string::npos);
  }
}

TEST(GocatorControlCodec, ReplyToAnotherCommandIsAProtocolError) {
  const auto frame = reply_frame(0x1001, 1, {});
  const auto reply = go::parse_reply(frame);
  EXPECT_THROW(go::check_reply(reply, go::CommandId::start), handeye::ProtocolError);
  try {
    go::check_reply(reply, go::CommandId::start);
  } catch (const handeye::CommandError&) {
    FAIL() << "a wrong id is not a refusal";
  } catch (const handeye::ProtocolError& e) {
    EXPECT_NE(std::string(e.what()).find("stop"), std::string::npos);
  }
}

TEST(GocatorControlCodec, MalformedReplies) {
  // size smaller than the reply header
  EXPECT_THROW(go::control_message_size(Bytes{0x06, 0, 0, 0}), go::DecodeError);
  // absurd size
  EXPECT_THROW(go::control_message_size(Bytes{0xFF, 0xFF, 0xFF, 0x7F}), go::DecodeError);
  // fewer than four bytes: not yet known
  EXPECT_FALSE(go::control_message_size(Bytes{0x0C, 0}).has_value());
  // size field disagrees with the frame
  EXPECT_THROW(go::parse_reply(Bytes{0x0C, 0, 0, 0, 0x11, 0x45, 1, 0, 0, 0}), go::DecodeError);
  // payload shorter than its fields
  const Bytes short_frame{0x0B, 0, 0, 0, 0x11, 0x45, 1, 0, 0, 0, 0x65};
  const auto short_version = go::parse_reply(short_frame);
  EXPECT_THROW(go::decode_protocol_version(short_version.payload), go::DecodeError);
  // read file: length beyond the reply
  Bytes p;
  le32(p, 100);
  p.insert(p.end(), {1, 2, 3});
  EXPECT_THROW(go::decode_read_file(p), go::DecodeError);
  try {
    go::decode_read_file(p);
  } catch (const go::DecodeError& e) {
    EXPECT_NE(std::string(e.what()).find("file contents"), std::string::npos);
    EXPECT_EQ(e.offset(), 4u);
  }
}

TEST(GocatorControlCodec, TimeStampAndLoadedJob) {
  const Bytes ts{0x88, 0x77, 0x66, 0x55, 0x44, 0x33, 0x22, 0x11};
  EXPECT_EQ(go::decode_time_stamp(ts), 0x1122334455667788ull);
  Bytes job;
  text(job, "calib.job", 64);
  job.push_back(1);
  const auto j = go::decode_loaded_job(job);
  EXPECT_EQ(j.name, "calib.job");
  EXPECT_TRUE(j.modified);
}

TEST(GocatorControlCodec, SensorSideRoundTrip) {
  go::SystemInfo info;
  info.serial_number = 77;
  info.part_number = "312340B-3R-R-01-T";
  info.firmware = {6, 1, 0, 30};
  const auto frame = go::encode_reply(0x4002, 1, go::encode_system_info_payload(info));
  const auto back = go::decode_system_info(go::parse_reply(frame).payload);
  EXPECT_EQ(back.serial_number, 77u);
  EXPECT_EQ(back.model(), "2340");
  EXPECT_EQ(back.firmware_string(), "6.1.0.30");

  go::SensorStates s;
  s.item_count = 17;
  s.sensor_state = 1;
  const auto st = go::decode_states(go::encode_states_payload(s));
  EXPECT_TRUE(st.running());
  EXPECT_EQ(st.item_count, 17u);

  const auto ping = go::encode_ping(42);
  const auto cmd = go::parse_command(ping);
  EXPECT_EQ(cmd.id, 0x100E);
  EXPECT_EQ(cmd.payload.size(), 8u);
  EXPECT_EQ(cmd.payload[0], 42);
}

TEST(GocatorControlCodec, StatusAndCommandNames) {
  EXPECT_EQ(go::status_name(-999), "item not found (-999)");
  EXPECT_EQ(go::status_name(12345), "status 12345");
  EXPECT_EQ(go::command_name(0x100D), "start");
  EXPECT_EQ(go::command_name(0x1234), "0x1234");
}

namespace {
void le16(Bytes& b, std::uint16_t v) {
  b.push_back(static_cast<std::uint8_t>(v));
  b.push_back(static_cast<std::uint8_t>(v >> 8));
}
}  // namespace

TEST(GocatorControlCodec, LegacyProbeIsGoSdksSixteenBytes) {
  // GoControl_DetectProtocolVersion: size 16 (counting itself), u32 0, u16 0x1100, three u16 0.
  EXPECT_EQ(go::encode_legacy_probe(), (Bytes{0x10, 0, 0, 0, 0, 0, 0, 0, 0x00, 0x11, 0, 0, 0, 0, 0, 0}));
  // Firmware 3.x answers with 40 bytes (size 40, reserved, id u64, status s64, major u64, minor u64).
  Bytes legacy;
  le32(legacy, 40);
  legacy.resize(40, 0);
  EXPECT_TRUE(go::is_legacy_probe_reply(legacy));
  // A later firmware refuses the unknown id 0 with an ordinary 10-byte reply.
  EXPECT_FALSE(go::is_legacy_probe_reply(reply_frame(0, -998, {})));
}

TEST(GocatorControlCodec, NewCommandIdsAndLogIn) {
  EXPECT_EQ(go::encode_command(go::CommandId::get_system_info_v2), (Bytes{0x06, 0, 0, 0, 0x10, 0x40}));
  EXPECT_EQ(go::encode_command(go::CommandId::get_encoder), (Bytes{0x06, 0, 0, 0, 0x1C, 0x10}));
  const auto login = go::encode_log_in(1, "secret");
  ASSERT_EQ(login.size(), 6u + 4u + 64u);
  EXPECT_EQ(login[0], 74);
  EXPECT_EQ(login[4], 0x03);
  EXPECT_EQ(login[5], 0x40);
  EXPECT_EQ((Bytes{login.begin() + 6, login.begin() + 10}), (Bytes{1, 0, 0, 0}));
  EXPECT_EQ(std::string(login.begin() + 10, login.begin() + 16), "secret");
  EXPECT_EQ(login[16], 0);
  const auto parsed = go::decode_log_in(std::span<const std::uint8_t>(login).subspan(6));
  EXPECT_EQ(parsed.user, 1);
  EXPECT_EQ(parsed.password, "secret");
}

// Get System Info V2 as GoControl_GetSensorInfoV2 and GoSensorInfo_ReadV2 read it.
Bytes system_info_v2_fixture(std::uint16_t local_size, std::uint32_t buddies) {
  Bytes p;
  le16(p, local_size);
  le32(p, 40123);  // id (serial)
  p.insert(p.end(), {192, 168, 1, 10});
  text(p, "312340B-3R-R-01-T", 32);  // part number
  p.insert(p.end(), {6, 1, 0, 30});  // firmware
  le32(p, 1);                        // state: running
  le32(p, 0);                        // role: main
  if (local_size >= 116) {
    text(p, "2340B", 32);
    text(p, "Gocator 2340B", 32);
  }
  for (std::size_t i = p.size(); i < 2u + local_size; ++i) p.push_back(0xEE);  // a newer firmware's extra bytes
  le32(p, 1);                                                                  // one remote sensor
  le16(p, 64);                                                                 // of 64 bytes
  for (int i = 0; i < 64; ++i) p.push_back(0xAA);
  le32(p, buddies);
  le16(p, 12);  // buddy entries of 12 bytes: id, state, 4 more
  for (std::uint32_t i = 0; i < buddies; ++i) {
    le32(p, 50000 + i);
    le32(p, 0);
    le32(p, 0xFFFFFFFF);
  }
  return p;
}

TEST(GocatorControlCodec, SystemInfoV2Reply) {
  const auto info = go::decode_system_info_v2(system_info_v2_fixture(124, 1));
  EXPECT_TRUE(info.v2);
  EXPECT_EQ(info.serial_number, 40123u);
  EXPECT_EQ(info.ip, (std::array<std::uint8_t, 4>{192, 168, 1, 10}));
  EXPECT_EQ(info.part_number, "312340B-3R-R-01-T");
  EXPECT_EQ(info.firmware_string(), "6.1.0.30");
  EXPECT_EQ(info.state, 1);
  EXPECT_EQ(info.model_number, "2340B");
  EXPECT_EQ(info.model(), "2340B");
  EXPECT_EQ(info.display_name, "Gocator 2340B");
  EXPECT_EQ(info.remote_sensor_count, 1u);
  EXPECT_EQ(info.buddy_count, 1u);
  EXPECT_EQ(info.buddy_id, 50000);

  // Early 5.3 firmware: 52 bytes, no names; the model comes from the part number.
  const auto early = go::decode_system_info_v2(system_info_v2_fixture(52, 0));
  EXPECT_EQ(early.model_number, "");
  EXPECT_EQ(early.model(), "2340");
  EXPECT_EQ(early.buddy_count, 0u);
}

TEST(GocatorControlCodec, SystemInfoV2Malformed) {
  EXPECT_THROW(go::decode_system_info_v2(system_info_v2_fixture(40, 0)), go::DecodeError);  // below 52
  auto cut = system_info_v2_fixture(116, 2);
  cut.resize(cut.size() - 5);  // the last buddy entry cut short
  EXPECT_THROW(go::decode_system_info_v2(cut), go::DecodeError);
  auto huge = system_info_v2_fixture(116, 0);
  huge[2 + 116] = 0xFF;  // remote count 0x...FF x 64 bytes runs past the end
  EXPECT_THROW(go::decode_system_info_v2(huge), go::DecodeError);
}

TEST(GocatorControlCodec, StatesItemsTwelveToSeventeen) {
  Bytes p;
  le32(p, 17);
  const std::uint32_t values[] = {0, 1, 0, 1, 0, 1, 100, 5, 0, 0, 0, /*12-17*/ 1, 2, 3, 1, 1, 7};
  for (auto v : values) le32(p, v);
  const auto s = go::decode_states(p);
  EXPECT_EQ(s.login_type, 1);
  EXPECT_TRUE(s.aligned());
  EXPECT_TRUE(s.in_playback());
  EXPECT_EQ(s.accelerator, 1u);
  EXPECT_EQ(s.voltage, 2u);
  EXPECT_EQ(s.cable_length, 3u);
  EXPECT_EQ(s.quick_edit, 1u);
  EXPECT_EQ(s.security, 1u);
  EXPECT_EQ(s.branding, 7u);
  EXPECT_FALSE(s.needs_log_in());  // logged in as admin

  // 15 items: security (16) is not sent and stays 0, as GoControl_GetStates leaves it.
  Bytes q;
  le32(q, 15);
  for (int i = 0; i < 15; ++i) le32(q, i < 11 ? 0u : 9u);
  const auto t = go::decode_states(q);
  EXPECT_EQ(t.quick_edit, 9u);
  EXPECT_EQ(t.security, 0u);
  // A count that promises item 16 but the reply ends first.
  Bytes r;
  le32(r, 16);
  for (int i = 0; i < 15; ++i) le32(r, 0);
  EXPECT_THROW(go::decode_states(r), go::DecodeError);
}

TEST(GocatorControlCodec, FileListAndEncoderReplies) {
  Bytes p;
  le32(p, 2);
  text(p, "handeye.job", 64);
  text(p, "_live.cfg", 64);
  EXPECT_EQ(go::decode_file_list(p), (std::vector<std::string>{"handeye.job", "_live.cfg"}));
  p.resize(p.size() - 1);
  EXPECT_THROW(go::decode_file_list(p), go::DecodeError);
  Bytes e{0xFE, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF};
  EXPECT_EQ(go::decode_encoder(e), -2);
}
