// Data and health channel codec. The fixtures are bytes written by hand from the offset tables of
// the protocol tables of docs/gocator-driver.md (checked against GoSDK's GoDataTypes.c, GoHealth.c and
// GoSerializer.c); round trips through the sensor-side encoder come on top, not instead.
#include "handeye/gocator/data_codec.h"
#include "handeye/gocator/data_encode.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace go = handeye::gocator;
using Bytes = std::vector<std::uint8_t>;

namespace {

// A uniform profile, attrSize 32: count 1, width 3, xScale 100000 nm, zScale 2000 nm,
// xOffset -5000 um, zOffset 1000 um, source 0, exposure 250, ranges {100, -32768, -50}.
const Bytes kUniformProfile = {
    0x2E, 0x00, 0x00, 0x00,  // size 46
    0x06, 0x80,              // type 6, last of the data set
    0x20, 0x00,              // attrSize 32
    0x01, 0x00, 0x00, 0x00,  // count
    0x03, 0x00, 0x00, 0x00,  // width
    0xA0, 0x86, 0x01, 0x00,  // xScale 100000 nm
    0xD0, 0x07, 0x00, 0x00,  // zScale 2000 nm
    0x78, 0xEC, 0xFF, 0xFF,  // xOffset -5000 um
    0xE8, 0x03, 0x00, 0x00,  // zOffset 1000 um
    0x00,                    // source top
    0xFA, 0x00, 0x00, 0x00,  // exposure 250
    0x00, 0x00, 0x00,        // reserved
    0x64, 0x00,              // range 100
    0x00, 0x80,              // range -32768: no point
    0xCE, 0xFF,              // range -50
};

// A stamp message, stampSize 56: frame 42, time 1000000 us, encoder -1, serial 12345.
Bytes stamp_fixture(bool last) {
  Bytes b = {0x46, 0x00,
             0x00, 0x00,  // size 70
             0x01, static_cast<std::uint8_t>(last ? 0x80 : 0x00),
             0x01, 0x00,
             0x00, 0x00,                                                             // count 1
             0x38, 0x00,                                                             // stampSize 56
             0x00, 0x00};                                                            // source, reserved
  const Bytes stamp = {0x2A, 0,    0,    0,    0,    0,    0,    0,                  // frameIndex 42
                       0x40, 0x42, 0x0F, 0,    0,    0,    0,    0,                  // timestamp 1e6 us
                       0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF,               // encoder -1
                       0,    0,    0,    0,    0,    0,    0,    0,                  // encoderAtZ
                       0,    0,    0,    0,    0,    0,    0,    0,                  // status
                       0x39, 0x30, 0,    0,                                          // serial 12345
                       0,    0,    0,    0,    0,    0,    0,    0,    0, 0, 0, 0};  // reserved
  b.insert(b.end(), stamp.begin(), stamp.end());
  return b;
}

// Health: two indicators, temperature 45 C and speed 1000 Hz.
const Bytes kHealth = {
    0x2E, 0x00, 0x00, 0x00, 0x00, 0x80,              // size 46, type 0, last
    0x02, 0x00, 0x00, 0x00,                          // count 2
    0x00, 0x00, 0x00, 0x00,                          // source, reserved
    0xD2, 0x07, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // id 2002, instance 0
    0x2D, 0,    0,    0,    0,    0,    0,    0,     // 45
    0x21, 0x4E, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00,  // id 20001, instance 0
    0xE8, 0x03, 0,    0,    0,    0,    0,    0,     // 1000
};

Bytes concat(std::initializer_list<Bytes> parts) {
  Bytes out;
  for (const auto& p : parts) out.insert(out.end(), p.begin(), p.end());
  return out;
}

void set_u32(Bytes& b, std::size_t at, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) b[at + static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
}

}  // namespace

TEST(GocatorDataCodec, HeaderFraming) {
  const auto h = go::peek_message_header(kUniformProfile);
  ASSERT_TRUE(h);
  EXPECT_EQ(h->size, 46u);
  EXPECT_EQ(h->type, 6);
  EXPECT_TRUE(h->last);
  EXPECT_FALSE(go::peek_message_header(Bytes{0x2E, 0, 0, 0, 0x06}).has_value());
}

TEST(GocatorDataCodec, UniformProfileFixtureScalesToMillimetres) {
  const auto view = go::decode_uniform_profile(kUniformProfile);
  EXPECT_EQ(view.attributes.attr_size, 32);
  EXPECT_EQ(view.attributes.count, 1u);
  EXPECT_EQ(view.attributes.width, 3u);
  EXPECT_EQ(view.attributes.exposure, 250u);
  EXPECT_FALSE(view.attributes.stream_step.has_value());
  std::vector<std::array<double, 2>> points;
  go::uniform_profile_points(view, 0, points);
  ASSERT_EQ(points.size(), 2u);  // the -32768 point is left out
  EXPECT_DOUBLE_EQ(points[0][0], -5.0);
  EXPECT_NEAR(points[0][1], 1.2, 1e-12);
  EXPECT_NEAR(points[1][0], -4.8, 1e-12);
  EXPECT_NEAR(points[1][1], 0.9, 1e-12);
}

TEST(GocatorDataCodec, StampFixture) {
  const auto m = go::decode_stamp(stamp_fixture(false));
  ASSERT_EQ(m.stamps.size(), 1u);
  EXPECT_EQ(m.stamp_size, 56);
  EXPECT_EQ(m.stamps[0].frame_index, 42u);
  EXPECT_EQ(m.stamps[0].timestamp, 1000000u);  // raw ticks
  EXPECT_EQ(m.stamps[0].encoder, -1);
  EXPECT_EQ(m.stamps[0].serial_number, 12345u);
  EXPECT_FALSE(m.stamps[0].ptp_time.has_value());
}

TEST(GocatorDataCodec, DataSetPairsStampAndProfile) {
  const auto sets = go::decode_data_stream(concat({stamp_fixture(false), kUniformProfile}));
  ASSERT_EQ(sets.size(), 1u);
  ASSERT_EQ(sets[0].profiles.size(), 1u);
  EXPECT_EQ(sets[0].profiles[0].frame_index, 42u);
  EXPECT_EQ(sets[0].profiles[0].timestamp_us, 976562u);  // 1e6 ticks / 1.024
  EXPECT_EQ(sets[0].profiles[0].points_mm.size(), 2u);
}

TEST(GocatorDataCodec, StampAfterProfileInTheSameSetStillPairs) {
  Bytes profile = kUniformProfile;
  profile[5] = 0x00;  // not last
  const auto sets = go::decode_data_stream(concat({profile, stamp_fixture(true)}));
  ASSERT_EQ(sets.size(), 1u);
  EXPECT_EQ(sets[0].profiles.at(0).frame_index, 42u);
}

TEST(GocatorDataCodec, StampTicksAreMicrosecondsTimesOnePointZeroTwoFour) {
  EXPECT_EQ(go::stamp_ticks_to_us(1024), 1000u);
  EXPECT_EQ(go::us_to_stamp_ticks(1000), 1024u);
  for (std::uint64_t us : {0ull, 1ull, 999ull, 123456789ull, 86400000000ull, 1ull << 60}) {
    EXPECT_EQ(go::stamp_ticks_to_us(go::us_to_stamp_ticks(us)), us) << us;
  }
}

TEST(GocatorDataCodec, HealthFixture) {
  const auto h = go::decode_health(kHealth);
  ASSERT_EQ(h.indicators.size(), 2u);
  go::HealthIndicators indicators;
  go::apply_health(h, indicators);
  EXPECT_EQ(indicators.internal_temperature_c, 45.0);
  EXPECT_EQ(indicators.speed_hz, 1000.0);
  EXPECT_FALSE(indicators.ethernet_drops.has_value());
  EXPECT_EQ(indicators.messages, 1u);
}

TEST(GocatorDataCodec, MeasurementFixture) {
  const Bytes m = {0x1E, 0,    0, 0,    0x0A, 0x80,  // size 30, type 10, last
                   0x02, 0,    0, 0,                 // count 2
                   0,    0,                          // reserved
                   0x07, 0x00,                       // id 7
                   0x39, 0x30, 0, 0,                 // 12345 -> 12.345
                   0x05, 0,    0, 0,                 // decision: pass, code 2
                   0,    0,    0, 0x80,              // INT32_MIN: invalid
                   0x00, 0,    0, 0};
  const auto d = go::decode_measurement(m);
  EXPECT_EQ(d.id, 7);
  ASSERT_EQ(d.values.size(), 2u);
  EXPECT_NEAR(*d.values[0].value, 12.345, 1e-12);
  EXPECT_TRUE(d.values[0].pass);
  EXPECT_EQ(d.values[0].decision_code, 2);
  EXPECT_FALSE(d.values[1].value.has_value());
  EXPECT_FALSE(d.values[1].pass);
}

TEST(GocatorDataCodec, PointCloudFixture) {
  // attrSize 32, count 1, width 2, xScale 1000 nm, zScale 1000 nm, offsets 0, camera index 1.
  Bytes m = {
      0x30, 0,    0,    0,    0x05, 0x80, 0x20, 0x00, 1, 0, 0,    0,    2,    0,    0,
      0,    0xE8, 0x03, 0,    0,    0xE8, 0x03, 0,    0, 0, 0,    0,    0,    0,    0,
      0,    0,    0x00, 0x0A, 0,    0,    0,    0x01, 0, 0, 0xE8, 0x03, 0xD0, 0x07,  // (1000, 2000) -> (1 mm, 2 mm)
      0x00, 0x80, 0x10, 0x00};                                                       // x invalid
  const auto v = go::decode_profile_point_cloud(m);
  EXPECT_EQ(v.attributes.camera_index, 1);
  std::vector<std::array<double, 2>> points;
  go::point_cloud_points(v, 0, points);
  ASSERT_EQ(points.size(), 1u);
  EXPECT_DOUBLE_EQ(points[0][0], 1.0);
  EXPECT_DOUBLE_EQ(points[0][1], 2.0);
}

TEST(GocatorDataCodec, ProfileIntensityFixture) {
  // attrSize 24: count 1, width 3, xScale, xOffset, source, exposure, camera, reserved; then u8 x3.
  const Bytes m = {0x23, 0, 0, 0, 0x07, 0x80, 0x18, 0x00, 1, 0, 0, 0, 3, 0, 0,  0,  0xA0, 0x86,
                   0x01, 0, 0, 0, 0,    0,    0,    0xFA, 0, 0, 0, 0, 0, 0, 10, 20, 30};
  const auto v = go::decode_profile_intensity(m);
  EXPECT_EQ(v.attributes.width, 3u);
  ASSERT_EQ(v.intensities.size(), 3u);
  EXPECT_EQ(v.intensities[2], 30);
}

TEST(GocatorDataCodec, LongerAttributeBlocksAreSkipped) {
  // attrSize 40 (stream step) and 60 (unknown trailing attributes): the ranges start after them.
  for (std::uint16_t attr_size : {40, 48, 60}) {
    Bytes m(kUniformProfile.begin(), kUniformProfile.begin() + 40);  // header + 32 bytes of attributes
    m[6] = static_cast<std::uint8_t>(attr_size);
    for (std::uint16_t i = 32; i < attr_size; ++i) m.push_back(i == 32 ? 3 : (i < 36 ? 0 : 0x5A));  // step 3
    m.insert(m.end(), kUniformProfile.begin() + 40, kUniformProfile.end());
    set_u32(m, 0, static_cast<std::uint32_t>(m.size()));
    const auto view = go::decode_uniform_profile(m);
    std::vector<std::array<double, 2>> points;
    go::uniform_profile_points(view, 0, points);
    ASSERT_EQ(points.size(), 2u) << attr_size;
    EXPECT_NEAR(points[1][1], 0.9, 1e-12) << attr_size;
    ASSERT_TRUE(view.attributes.stream_step.has_value());
    EXPECT_EQ(*view.attributes.stream_step, 3);
  }
}

TEST(GocatorDataCodec, UnknownTypesAreSkippedBySize) {
  Bytes unknown = {0x0A, 0, 0, 0, 0x63, 0x00, 1, 2, 3, 4};  // type 99, not last
  Bytes surface = {0x08, 0, 0, 0, 0x08, 0x00, 9, 9};        // type 8 (uniform surface), unused here
  const auto sets = go::decode_data_stream(concat({unknown, stamp_fixture(false), surface, kUniformProfile}));
  ASSERT_EQ(sets.size(), 1u);
  EXPECT_EQ(sets[0].unknown_messages, 2u);
  EXPECT_EQ(sets[0].profiles.at(0).frame_index, 42u);
}

TEST(GocatorDataCodec, SeveralProfilesInOneMessage) {
  go::ProfileAttributes a;
  a.attr_size = 40;
  a.count = 3;
  a.width = 4;
  a.x_scale_nm = 500000;
  a.z_scale_nm = 1000;
  std::vector<std::int16_t> ranges(12);
  for (std::size_t i = 0; i < ranges.size(); ++i) ranges[i] = static_cast<std::int16_t>(i * 10);
  ranges[5] = go::kInvalidRange;
  std::vector<go::Stamp> stamps(3);
  for (std::size_t i = 0; i < 3; ++i) stamps[i].frame_index = 100 + i;
  Bytes stream;
  go::append_stamp_message(stream, 0, stamps, false, 64);
  go::append_uniform_profile_message(stream, a, ranges, true);
  const auto sets = go::decode_data_stream(stream);
  ASSERT_EQ(sets.size(), 1u);
  ASSERT_EQ(sets[0].profiles.size(), 3u);
  EXPECT_EQ(sets[0].profiles[1].frame_index, 101u);
  EXPECT_EQ(sets[0].profiles[1].points_mm.size(), 3u);  // point 5 = profile 1, index 1
  EXPECT_DOUBLE_EQ(sets[0].profiles[2].points_mm[3][0], 1.5);
  EXPECT_DOUBLE_EQ(sets[0].profiles[2].points_mm[3][1], 0.11);
}

TEST(GocatorDataCodec, RoundTripThroughTheEncoder) {
  go::ProfileAttributes a;
  a.attr_size = 48;
  a.count = 1;
  a.width = 1280;
  a.x_scale_nm = 151839;
  a.z_scale_nm = 3300;
  a.x_offset_um = -97000;
  a.z_offset_um = 12000;
  std::vector<std::int16_t> ranges(1280);
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    ranges[i] = (i % 7 == 0) ? go::kInvalidRange : static_cast<std::int16_t>(static_cast<int>(i) * 25 - 16000);
  }
  go::Stamp stamp;
  stamp.frame_index = 9;
  stamp.timestamp = go::us_to_stamp_ticks(123456789);
  stamp.ptp_time = 77;
  Bytes stream;
  go::append_stamp_message(stream, 0, std::span<const go::Stamp>(&stamp, 1), false, 64);
  go::append_uniform_profile_message(stream, a, ranges, true);
  const auto m = go::decode_stamp(std::span<const std::uint8_t>(stream).first(14 + 64));
  EXPECT_EQ(m.stamps.at(0).ptp_time, 77u);
  const auto sets = go::decode_data_stream(stream);
  const auto& p = sets.at(0).profiles.at(0);
  EXPECT_EQ(p.frame_index, 9u);
  EXPECT_EQ(p.timestamp_us, 123456789u);
  std::size_t k = 0;
  for (std::size_t i = 0; i < ranges.size(); ++i) {
    if (ranges[i] == go::kInvalidRange) continue;
    ASSERT_LT(k, p.points_mm.size());
    EXPECT_NEAR(p.points_mm[k][0], -97.0 + 0.151839 * static_cast<double>(i), 1e-9);
    EXPECT_NEAR(p.points_mm[k][1], 12.0 + 0.0033 * ranges[i], 1e-9);
    ++k;
  }
  EXPECT_EQ(k, p.points_mm.size());
}

TEST(GocatorDataCodec, EveryByteBoundarySplitDecodesTheSame) {
  const Bytes stream = concat({stamp_fixture(false), kUniformProfile, kHealth, stamp_fixture(false), kUniformProfile});
  for (std::size_t cut = 0; cut <= stream.size(); ++cut) {
    std::vector<go::DataSet> sets;
    go::DataStreamDecoder decoder([&](go::DataSet& s) { sets.push_back(std::move(s)); });
    decoder.feed(std::span<const std::uint8_t>(stream).first(cut));
    decoder.feed(std::span<const std::uint8_t>(stream).subspan(cut));
    ASSERT_EQ(sets.size(), 3u) << "cut at " << cut;
    EXPECT_EQ(sets[0].profiles.at(0).points_mm.size(), 2u);
    EXPECT_EQ(sets[1].health.size(), 1u);
    EXPECT_EQ(decoder.buffered(), 0u);
  }
  // And one byte at a time.
  std::size_t count = 0;
  go::DataStreamDecoder decoder([&](go::DataSet&) { ++count; });
  for (auto b : stream) decoder.feed(std::span<const std::uint8_t>(&b, 1));
  EXPECT_EQ(count, 3u);
}

// --- malformed messages: each is a DecodeError, never a read out of bounds -----------------

TEST(GocatorDataCodec, SizeSmallerThanTheHeader) {
  EXPECT_THROW(go::decode_data_stream(Bytes{0x05, 0, 0, 0, 0x06, 0x80, 0, 0}), go::DecodeError);
  EXPECT_THROW(go::decode_data_stream(Bytes{0x00, 0, 0, 0, 0x06, 0x80}), go::DecodeError);
}

TEST(GocatorDataCodec, AbsurdSize) {
  EXPECT_THROW(go::decode_data_stream(Bytes{0xEF, 0xBE, 0xAD, 0xDE, 0x06, 0x80}), go::DecodeError);
}

TEST(GocatorDataCodec, SizeSmallerThanTheProfileAttributes) {
  // size 10: header + attrSize only.
  EXPECT_THROW(go::decode_data_stream(Bytes{0x0A, 0, 0, 0, 0x06, 0x80, 0x20, 0x00, 0, 0}), go::DecodeError);
}

TEST(GocatorDataCodec, AttrSizePastTheEnd) {
  Bytes m = kUniformProfile;
  m[6] = 0xFF;  // attrSize 255 in a 46-byte message
  try {
    go::decode_uniform_profile(m);
    FAIL();
  } catch (const go::DecodeError& e) {
    EXPECT_NE(std::string(e.what()).find("attrSize 255"), std::string::npos);
    EXPECT_EQ(e.offset(), 6u);
  }
}

TEST(GocatorDataCodec, AttrSizeTooSmall) {
  Bytes m = kUniformProfile;
  m[6] = 8;
  EXPECT_THROW(go::decode_uniform_profile(m), go::DecodeError);
}

TEST(GocatorDataCodec, CountTimesWidthPastTheEnd) {
  Bytes m = kUniformProfile;
  set_u32(m, 12, 4);  // width 4: 8 bytes of ranges needed, 6 there
  EXPECT_THROW(go::decode_uniform_profile(m), go::DecodeError);
  set_u32(m, 12, 0x40000000);  // width so large that count x width x 2 overflows 32 bits
  set_u32(m, 8, 0x40000000);
  EXPECT_THROW(go::decode_uniform_profile(m), go::DecodeError);
}

TEST(GocatorDataCodec, StampCountPastTheEndAndShortStamp) {
  Bytes s = stamp_fixture(true);
  set_u32(s, 6, 2);  // two stamps announced, one there
  EXPECT_THROW(go::decode_stamp(s), go::DecodeError);
  s = stamp_fixture(true);
  s[10] = 16;  // stampSize 16
  EXPECT_THROW(go::decode_stamp(s), go::DecodeError);
}

TEST(GocatorDataCodec, HealthAndMeasurementCountsPastTheEnd) {
  Bytes h = kHealth;
  set_u32(h, 6, 3);
  EXPECT_THROW(go::decode_health(h), go::DecodeError);
  Bytes m = {0x0E, 0, 0, 0, 0x0A, 0x80, 0x05, 0, 0, 0, 0, 0, 0x07, 0x00};
  EXPECT_THROW(go::decode_measurement(m), go::DecodeError);
}

TEST(GocatorDataCodec, ProfileWithoutStampOrMismatchedStamps) {
  EXPECT_THROW(go::decode_data_stream(kUniformProfile), go::DecodeError);
  go::ProfileAttributes a;
  a.count = 3;
  a.width = 1;
  a.x_scale_nm = a.z_scale_nm = 1000;
  std::vector<std::int16_t> ranges(3, 0);
  std::vector<go::Stamp> stamps(2);
  Bytes stream;
  go::append_stamp_message(stream, 0, stamps, false);
  go::append_uniform_profile_message(stream, a, ranges, true);
  EXPECT_THROW(go::decode_data_stream(stream), go::DecodeError);
}

TEST(GocatorDataCodec, AbsurdProfileCountIsBounded) {
  // width 0, count 2^32-1: no data bytes needed, but billions of profiles would be decoded.
  Bytes m = kUniformProfile;
  set_u32(m, 8, 0xFFFFFFFF);
  set_u32(m, 12, 0);
  EXPECT_THROW(go::decode_data_stream(concat({stamp_fixture(false), m})), go::DecodeError);
}

TEST(GocatorDataCodec, DataSetWithoutEndIsBounded) {
  Bytes stream;
  const Bytes unknown = {0x06, 0, 0, 0, 0x63, 0x00};  // type 99, never last
  for (std::size_t i = 0; i <= go::kMaxMessagesPerDataSet; ++i)
    stream.insert(stream.end(), unknown.begin(), unknown.end());
  EXPECT_THROW(go::decode_data_stream(stream), go::DecodeError);
}

TEST(GocatorDataCodec, DecoderStaysBrokenAfterAnError) {
  go::DataStreamDecoder decoder([](go::DataSet&) {});
  EXPECT_THROW(decoder.feed(Bytes{0x01, 0, 0, 0, 0, 0}), go::DecodeError);
  EXPECT_THROW(decoder.feed(stamp_fixture(true)), handeye::ProtocolError);
  decoder.reset();
  EXPECT_NO_THROW(decoder.feed(stamp_fixture(true)));
  EXPECT_EQ(decoder.data_sets(), 1u);
}

TEST(GocatorDataCodec, TruncatedMessagesAtEveryLengthNeverThrowPastBounds) {
  // Every prefix of a valid message, decoded as a whole message with a patched size, must either
  // decode or throw DecodeError (ASan watches the reads).
  for (std::size_t n = 6; n < kUniformProfile.size(); ++n) {
    Bytes m(kUniformProfile.begin(), kUniformProfile.begin() + static_cast<std::ptrdiff_t>(n));
    set_u32(m, 0, static_cast<std::uint32_t>(n));
    EXPECT_THROW(go::decode_uniform_profile(m), go::DecodeError) << n;
  }
  for (std::size_t n = 6; n < 70; ++n) {
    Bytes s = stamp_fixture(true);
    s.resize(n);
    set_u32(s, 0, static_cast<std::uint32_t>(n));
    EXPECT_THROW(go::decode_stamp(s), go::DecodeError) << n;
  }
}

// The encoder (the mock sensor's) and the decoder agree on the optional attributes of every profile
// type, and on where the data starts after attributes the decoder does not know.
TEST(GocatorDataCodec, OptionalAttributesRoundTripForEveryProfileType) {
  go::ProfileAttributes a;
  a.count = 1;
  a.width = 2;
  a.x_scale_nm = 1000;
  a.z_scale_nm = 1000;
  a.stream_step = 3;
  a.stream_step_id = 4;
  a.arrayed_count = 5;
  a.arrayed_index = 6;
  const auto check = [](const go::ProfileAttributes& got, std::uint16_t extra) {
    EXPECT_EQ(got.stream_step.has_value(), extra >= 8) << extra;
    EXPECT_EQ(got.arrayed_count.has_value(), extra >= 16) << extra;
    if (extra >= 8) {
      EXPECT_EQ(*got.stream_step_id, 4) << extra;
    }
    if (extra >= 16) {
      EXPECT_EQ(*got.arrayed_index, 6) << extra;
    }
  };
  for (std::uint16_t extra : {0, 8, 16, 20}) {
    Bytes m;
    a.attr_size = static_cast<std::uint16_t>(32 + extra);
    const std::int16_t ranges[] = {7, -32768};
    go::append_uniform_profile_message(m, a, ranges, true);
    const auto uniform = go::decode_uniform_profile(m);
    check(uniform.attributes, extra);
    std::vector<std::array<double, 2>> points;
    go::uniform_profile_points(uniform, 0, points);
    ASSERT_EQ(points.size(), 1u) << extra;
    EXPECT_DOUBLE_EQ(points[0][1], 0.007);

    m.clear();
    const std::array<std::int16_t, 2> raw[] = {{1, 2}, {3, 4}};
    go::append_point_cloud_message(m, a, raw, true);
    const auto cloud = go::decode_profile_point_cloud(m);
    check(cloud.attributes, extra);
    go::point_cloud_points(cloud, 0, points);
    ASSERT_EQ(points.size(), 2u) << extra;
    EXPECT_DOUBLE_EQ(points[1][0], 0.003);

    m.clear();
    a.attr_size = static_cast<std::uint16_t>(24 + extra);
    const std::uint8_t intensities[] = {10, 20};
    go::append_profile_intensity_message(m, a, intensities, true);
    const auto intensity = go::decode_profile_intensity(m);
    check(intensity.attributes, extra);
    ASSERT_EQ(intensity.intensities.size(), 2u) << extra;
    EXPECT_EQ(intensity.intensities[1], 20) << extra;
  }
}

// --- limits from the sensor's job ----------------------------------------------------------

namespace {

Bytes uniform_frame(std::uint32_t width, bool intensity = false) {
  go::ProfileAttributes a;
  a.attr_size = 48;
  a.count = 1;
  a.width = width;
  a.x_scale_nm = 150000;
  a.z_scale_nm = 1000;
  Bytes m = stamp_fixture(false);
  if (intensity) {
    go::ProfileAttributes ia = a;
    ia.attr_size = 32;
    go::append_profile_intensity_message(m, ia, std::vector<std::uint8_t>(width, 9), false);
  }
  go::append_uniform_profile_message(m, a, std::vector<std::int16_t>(width, 5), true);
  return m;
}

go::DataLimits limits_of_1280() {
  go::DataLimits l;
  l.max_profile_width = 1440;
  l.max_message_size = 71303;
  l.width_basis = "the live job: XSpacingCount 1280 + 1/8";
  l.message_basis = "the job";
  return l;
}

}  // namespace

TEST(GocatorDataLimits, AProfileAsWideAsTheLimitPassesOneMorePointIsRefusedNamingTheNumbers) {
  std::size_t sets = 0;
  go::DataStreamDecoder at_limit([&](go::DataSet&) { ++sets; }, limits_of_1280());
  at_limit.feed(uniform_frame(1440));
  EXPECT_EQ(sets, 1u);
  go::DataStreamDecoder over([&](go::DataSet&) { ++sets; }, limits_of_1280());
  try {
    over.feed(uniform_frame(1441));
    FAIL();
  } catch (const go::DecodeError& e) {
    EXPECT_STREQ(e.what(),
                 "uniform profile: width 1441 exceeds the limit of 1440 points (the live job: XSpacingCount 1280 + "
                 "1/8) (at byte 12)");
  }
  EXPECT_EQ(sets, 1u);
  // Intensities are profiles too.
  go::DataStreamDecoder intensity([](go::DataSet&) {}, limits_of_1280());
  EXPECT_THROW(intensity.feed(uniform_frame(1441, true)), go::DecodeError);
  // Without a job (the default limits) the same profile is taken.
  go::DataStreamDecoder global([&](go::DataSet&) { ++sets; });
  global.feed(uniform_frame(4000));
  EXPECT_EQ(sets, 2u);
}

TEST(GocatorDataLimits, AMessageOverTheLimitIsRefusedFromItsHeaderAlone) {
  go::DataStreamDecoder decoder([](go::DataSet&) {}, limits_of_1280());
  const Bytes header = {0x00, 0x00, 0xC0, 0x03, 0x06, 0x80};  // size 62914560 (60 MiB), uniform profile
  try {
    decoder.feed(header);
    FAIL();
  } catch (const go::DecodeError& e) {
    EXPECT_STREQ(e.what(), "data message: size 62914560 exceeds the limit of 71303 bytes (the job) (at byte 0)");
  }
  // The global cap lets the same header wait for its body (64 MiB).
  go::DataStreamDecoder global([](go::DataSet&) {});
  EXPECT_NO_THROW(global.feed(header));
  EXPECT_EQ(global.buffered(), header.size());
}
