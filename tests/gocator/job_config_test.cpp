// The live job file (_live.cfg): parsing the settings that decide what the sensor streams, and
// the checks that refuse a job handeye cannot use. Fixtures are XML written by hand in the
// structure GoSDK reads (GoSensor_ReadConfig, GoSetup_ReadConfig, GoEthernet_Read).
#include "handeye/gocator/job_config.h"

#include "handeye/gocator/decode_error.h"

#include <gtest/gtest.h>

namespace go = handeye::gocator;

namespace {

const char* kProfileJob = R"(<?xml version="1.0" encoding="UTF-8"?>
<!-- written by a Gocator 2340 -->
<Configuration version="101">
  <Setup>
    <ScanMode options="0,2,3">2</ScanMode>
    <Trigger>
      <Source options="0,1,2,3">0</Source>
      <FrameRate min="10" max="5000">  250.5 </FrameRate>
    </Trigger>
  </Setup>
  <Tools options="" />
  <Output>
    <Ethernet>
      <Protocol>0</Protocol>
      <Videos options="0"></Videos>
      <Profiles options="0,1">0,1</Profiles>
      <Surfaces options="0"/>
      <Measurements options="">&#48;</Measurements>
    </Ethernet>
  </Output>
</Configuration>
)";

bool mentions(const std::vector<std::string>& problems, const std::string& what) {
  for (const auto& p : problems) {
    if (p.find(what) != std::string::npos) return true;
  }
  return false;
}

}  // namespace

TEST(GocatorJobConfig, ParsesTheSettingsThatDecideWhatStreams) {
  const auto job = go::parse_job_config(kProfileJob);
  EXPECT_EQ(job.version, 101);
  EXPECT_EQ(job.scan_mode, 2);
  EXPECT_EQ(job.trigger_source, 0);
  EXPECT_DOUBLE_EQ(*job.frame_rate_hz, 250.5);
  EXPECT_EQ(job.ethernet_protocol, 0);
  EXPECT_EQ(job.profile_outputs, (std::vector<std::uint32_t>{0, 1}));
  EXPECT_TRUE(job.surface_outputs.empty());
  EXPECT_TRUE(go::job_problems(job).empty());
  EXPECT_EQ(go::describe_job_output(job),
            "Ethernet output: protocol Gocator, Profiles 0,1, Surfaces none; scan mode Profile");
}

TEST(GocatorJobConfig, EachProblemSaysWhatToChange) {
  go::JobConfig job = go::parse_job_config(kProfileJob);
  job.scan_mode = 3;
  job.ethernet_protocol = 3;
  job.profile_outputs.clear();
  job.trigger_source = 1;
  const auto problems = go::job_problems(job);
  ASSERT_EQ(problems.size(), 4u);
  EXPECT_TRUE(mentions(problems, "scan mode is Surface (3): set Scan Mode to Profile"));
  EXPECT_TRUE(mentions(problems, "protocol is ASCII (3): set Output > Ethernet > Protocol to Gocator"));
  EXPECT_TRUE(mentions(problems, "select the Profile (Top) output"));
  EXPECT_TRUE(
      mentions(problems, "trigger source is Encoder (1): set Trigger > Source to Time (free running) or Software"));

  go::JobConfig software = go::parse_job_config(kProfileJob);
  EXPECT_FALSE(go::trigger_mismatch(software, go::TriggerMode::free));
  EXPECT_EQ(*go::trigger_mismatch(software, go::TriggerMode::software),
            "the job's trigger source is Time (0) but the capture is software-triggered: set Trigger > Source to "
            "Software in the job, or capture with the other trigger mode");
  software.trigger_source = 3;
  EXPECT_TRUE(go::job_problems(software).empty());
  EXPECT_FALSE(go::trigger_mismatch(software, go::TriggerMode::software));
  EXPECT_TRUE(go::trigger_mismatch(software, go::TriggerMode::free));

  const auto empty = go::job_problems(go::JobConfig{});
  EXPECT_TRUE(mentions(empty, "scan mode is not set"));
}

TEST(GocatorJobConfig, MalformedFilesAreDecodeErrors) {
  for (const char* bad :
       {"", "<Configuration>", "<Configuration></Setup>", "<A><B></A></B>", "text", "<Configuration a=1/>",
        "<Configuration>&bogus;</Configuration>", "<C/><D/>",
        "<Configuration><Setup><ScanMode>two</ScanMode></Setup></Configuration>",
        "<Configuration><Output><Ethernet><Profiles>0,,1</Profiles></Ethernet></Output></Configuration>",
        "<Job version=\"101\"/>", "<!-- open"}) {
    EXPECT_THROW(go::parse_job_config(bad), go::DecodeError) << bad;
  }
  std::string deep;
  for (int i = 0; i < 100; ++i) deep += "<a>";
  EXPECT_THROW(go::parse_job_config(deep), go::DecodeError);
}

TEST(GocatorJobConfig, SensorSideFilesReadBack) {
  go::JobConfig job;
  job.scan_mode = 2;
  job.ethernet_protocol = 0;
  job.profile_outputs = {0};
  job.trigger_source = 3;
  job.frame_rate_hz = 200;
  const auto back = go::parse_job_config(go::encode_job_config(job));
  EXPECT_EQ(back.version, 101);
  EXPECT_EQ(back.scan_mode, 2);
  EXPECT_EQ(back.trigger_source, 3);
  EXPECT_EQ(back.frame_rate_hz, 200.0);
  EXPECT_EQ(back.profile_outputs, (std::vector<std::uint32_t>{0}));
  EXPECT_TRUE(go::job_problems(back).empty());
  // The transformation file parses as XML with GoSDK's schema version 100 (GoSensor_ReadTransform).
  const auto tfm = go::encode_live_transform();
  EXPECT_NE(tfm.find("<Transform version=\"100\">"), std::string::npos);
  EXPECT_THROW(go::parse_job_config(tfm), go::DecodeError);  // not a Configuration
}

TEST(GocatorJobConfig, TheJobsProfileWidthBoundsTheDataChannel) {
  // A 2340's job as the mock writes it: uniform spacing, 1280 points, 1280 camera columns.
  go::JobConfig job;
  job.profile_outputs = {0};
  const auto back = go::parse_job_config(go::encode_job_config(job));
  EXPECT_EQ(back.uniform_spacing, 1);
  EXPECT_EQ(back.x_spacing_count, 1280u);
  EXPECT_EQ(back.camera_width, 1280u);
  const auto limits = go::job_data_limits(back);
  EXPECT_EQ(limits.max_profile_width, 1440u);               // 1280 + 1/8
  EXPECT_EQ(limits.max_message_size, 65543u + 1440u * 4u);  // 71303: header + one point-cloud profile
  EXPECT_EQ(limits.width_basis, "the live job: XSpacingCount 1280 + 1/8");
  EXPECT_EQ(limits.message_basis,
            "the most the live job can produce: 1 profile output x 1440 points x 4 bytes + 65543 bytes of header");

  // Without uniform spacing a profile has a point per camera column at most; a buddy's larger
  // device counts; two outputs may share a message.
  const char* unresampled = R"(<Configuration version="101"><Setup>
    <UniformSpacingEnabled used="1" value="1">0</UniformSpacingEnabled>
    <Devices>
      <Device role="0"><FrontCamera><Width>640</Width></FrontCamera><XSpacingCount>1280</XSpacingCount></Device>
      <Device role="1"><FrontCamera><Width>800</Width></FrontCamera><XSpacingCount>1280</XSpacingCount></Device>
    </Devices></Setup>
    <Output><Ethernet><Profiles>0,1</Profiles></Ethernet></Output></Configuration>)";
  const auto raw = go::job_data_limits(go::parse_job_config(unresampled));
  EXPECT_EQ(raw.max_profile_width, 900u);
  EXPECT_EQ(raw.max_message_size, 65543u + 2u * 900u * 4u);
  EXPECT_EQ(raw.width_basis, "the live job: FrontCamera/Width 800 + 1/8");

  // A job that does not say its width (or says 0) leaves the global caps.
  const auto none = go::job_data_limits(go::parse_job_config(kProfileJob));
  EXPECT_EQ(none.max_profile_width, 0u);
  EXPECT_EQ(none.max_message_size, go::kMaxDataMessageSize);
  EXPECT_TRUE(none.message_basis.empty());
  go::JobConfig zero = back;
  zero.x_spacing_count = 0;
  EXPECT_EQ(go::job_data_limits(zero).max_message_size, go::kMaxDataMessageSize);
}
