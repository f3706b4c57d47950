// Fuzzes the live job parser (_live.cfg, read from the sensor with the file-read command): a
// small XML reader and the job checks. Any input either parses or throws DecodeError.
#include "handeye/gocator/job_config.h"

#include "handeye/gocator/decode_error.h"

#include <cstdint>
#include <cstdlib>
#include <string_view>

namespace go = handeye::gocator;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  try {
    const auto job = go::parse_job_config(text);
    (void)go::job_problems(job);
    (void)go::trigger_mismatch(job, go::TriggerMode::free);
    (void)go::trigger_mismatch(job, go::TriggerMode::software);
    (void)go::describe_job_output(job);
    // What the sensor side writes from it must read back to the same settings.
    const auto back = go::parse_job_config(go::encode_job_config(job));
    if (back.scan_mode != job.scan_mode.value_or(2) || back.profile_outputs != job.profile_outputs) std::abort();
  } catch (const go::DecodeError&) {
  }
  return 0;
}
