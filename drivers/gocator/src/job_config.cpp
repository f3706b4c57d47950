#include "handeye/gocator/job_config.h"

#include "handeye/gocator/decode_error.h"

#include <charconv>
#include <cstdio>
#include <map>
#include <memory>

namespace handeye::gocator {

namespace {

constexpr std::size_t kMaxDepth = 64;
constexpr std::size_t kMaxElements = 200000;

struct Element {
  std::string name;
  std::map<std::string, std::string, std::less<>> attributes;
  std::string text;
  std::vector<std::unique_ptr<Element>> children;

  const Element* child(std::string_view n) const {
    for (const auto& c : children) {
      if (c->name == n) return c.get();
    }
    return nullptr;
  }
  // "Setup/Trigger/Source"
  const Element* path(std::string_view p) const {
    const Element* e = this;
    while (e != nullptr && !p.empty()) {
      const auto slash = p.find('/');
      e = e->child(p.substr(0, slash));
      p = slash == std::string_view::npos ? std::string_view{} : p.substr(slash + 1);
    }
    return e;
  }
};

// The subset of XML a sensor writes: a declaration, comments, elements with quoted attributes,
// text with the five predefined entities and numeric references below 0x80, CDATA. No DTDs.
class XmlParser {
 public:
  explicit XmlParser(std::string_view text) : s_(text) {}

  std::unique_ptr<Element> document() {
    skip_misc();
    if (!at("<")) fail("expected the root element");
    auto root = element(0);
    skip_misc();
    if (pos_ != s_.size()) fail("text after the root element");
    return root;
  }

 private:
  [[noreturn]] void fail(const std::string& what) const { throw DecodeError("job file (XML): " + what, pos_); }
  bool at(std::string_view t) const { return s_.substr(pos_, t.size()) == t; }
  static bool space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }
  static bool name_char(char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' || c == '-' ||
           c == '.' || c == ':';
  }
  void skip_space() {
    while (pos_ < s_.size() && space(s_[pos_])) ++pos_;
  }
  void skip_past(std::string_view end, const char* what) {
    const auto at_end = s_.find(end, pos_);
    if (at_end == std::string_view::npos) fail(std::string("unterminated ") + what);
    pos_ = at_end + end.size();
  }
  // Whitespace, comments and processing instructions between elements.
  void skip_misc() {
    while (true) {
      skip_space();
      if (at("<?")) {
        skip_past("?>", "declaration");
      } else if (at("<!--")) {
        skip_past("-->", "comment");
      } else {
        return;
      }
    }
  }
  std::string name() {
    const auto begin = pos_;
    while (pos_ < s_.size() && name_char(s_[pos_])) ++pos_;
    if (pos_ == begin) fail("expected a name");
    return std::string(s_.substr(begin, pos_ - begin));
  }
  void append_entity(std::string& out) {
    const auto end = s_.find(';', pos_);
    if (end == std::string_view::npos || end - pos_ > 10) fail("unterminated entity");
    const auto entity = s_.substr(pos_ + 1, end - pos_ - 1);
    if (entity == "lt") out += '<';
    else if (entity == "gt") out += '>';
    else if (entity == "amp") out += '&';
    else if (entity == "quot") out += '"';
    else if (entity == "apos") out += '\'';
    else if (entity.size() > 1 && entity[0] == '#') {
      unsigned value = 0;
      const bool hex = entity[1] == 'x';
      const auto digits = entity.substr(hex ? 2 : 1);
      const auto [p, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value, hex ? 16 : 10);
      if (ec != std::errc() || p != digits.data() + digits.size() || value == 0 || value >= 0x80) {
        fail("unsupported character reference &" + std::string(entity) + ";");
      }
      out += static_cast<char>(value);
    } else {
      fail("unknown entity &" + std::string(entity) + ";");
    }
    pos_ = end + 1;
  }
  std::string attribute_value() {
    if (pos_ >= s_.size() || (s_[pos_] != '"' && s_[pos_] != '\'')) fail("expected a quoted attribute value");
    const char quote = s_[pos_++];
    std::string out;
    while (pos_ < s_.size() && s_[pos_] != quote) {
      if (s_[pos_] == '<') fail("'<' in an attribute value");
      if (s_[pos_] == '&') {
        append_entity(out);
      } else {
        out += s_[pos_++];
      }
    }
    if (pos_ >= s_.size()) fail("unterminated attribute value");
    ++pos_;
    return out;
  }
  std::unique_ptr<Element> element(std::size_t depth) {
    if (depth >= kMaxDepth) fail("elements nested deeper than " + std::to_string(kMaxDepth));
    if (++elements_ > kMaxElements) fail("more than " + std::to_string(kMaxElements) + " elements");
    ++pos_;  // '<'
    auto e = std::make_unique<Element>();
    e->name = name();
    while (true) {
      skip_space();
      if (at("/>")) {
        pos_ += 2;
        return e;
      }
      if (at(">")) {
        ++pos_;
        break;
      }
      std::string key = name();
      skip_space();
      if (!at("=")) fail("expected '=' after attribute " + key);
      ++pos_;
      skip_space();
      e->attributes[std::move(key)] = attribute_value();
    }
    while (true) {
      if (pos_ >= s_.size()) fail("element <" + e->name + "> is not closed");
      if (at("</")) {
        pos_ += 2;
        const auto closing = name();
        if (closing != e->name) fail("</" + closing + "> closes <" + e->name + ">");
        skip_space();
        if (!at(">")) fail("expected '>'");
        ++pos_;
        return e;
      }
      if (at("<!--")) {
        skip_past("-->", "comment");
      } else if (at("<![CDATA[")) {
        const auto begin = pos_ + 9;
        skip_past("]]>", "CDATA section");
        e->text.append(s_.substr(begin, pos_ - 3 - begin));
      } else if (at("<?")) {
        skip_past("?>", "processing instruction");
      } else if (at("<!")) {
        fail("declarations inside the document are not supported");
      } else if (at("<")) {
        e->children.push_back(element(depth + 1));
      } else if (s_[pos_] == '&') {
        append_entity(e->text);
      } else {
        e->text += s_[pos_++];
      }
    }
  }

  std::string_view s_;
  std::size_t pos_ = 0;
  std::size_t elements_ = 0;
};

std::string_view trimmed(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r' || s.front() == '\n')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r' || s.back() == '\n')) s.remove_suffix(1);
  return s;
}

template <class T>
T number(std::string_view text, const std::string& field) {
  const auto t = trimmed(text);
  T value{};
  const auto [p, ec] = std::from_chars(t.data(), t.data() + t.size(), value);
  if (t.empty() || ec != std::errc() || p != t.data() + t.size()) {
    throw DecodeError("job file: " + field + " is '" + std::string(t.substr(0, 40)) + "', not a number", 0);
  }
  return value;
}

template <class T>
std::optional<T> optional_number(const Element& root, const char* path) {
  const Element* e = root.path(path);
  if (e == nullptr) return std::nullopt;
  return number<T>(e->text, path);
}

// "0,1" -> {0, 1}; "" -> {}.
std::vector<std::uint32_t> id_list(const Element& root, const char* path) {
  std::vector<std::uint32_t> ids;
  const Element* e = root.path(path);
  if (e == nullptr) return ids;
  std::string_view rest = e->text;
  while (!trimmed(rest).empty()) {
    const auto comma = rest.find(',');
    ids.push_back(number<std::uint32_t>(rest.substr(0, comma), path));
    if (comma == std::string_view::npos) break;
    rest = rest.substr(comma + 1);
  }
  return ids;
}

std::string list_text(const std::vector<std::uint32_t>& ids) {
  if (ids.empty()) return "none";
  std::string out;
  for (auto id : ids) out += (out.empty() ? "" : ",") + std::to_string(id);
  return out;
}

std::string csv(const std::vector<std::uint32_t>& ids) {
  std::string out;
  for (auto id : ids) out += (out.empty() ? "" : ",") + std::to_string(id);
  return out;
}

}  // namespace

JobConfig parse_job_config(std::string_view xml) {
  const auto root = XmlParser(xml).document();
  if (root->name != "Configuration") {
    throw DecodeError("job file: the root element is <" + root->name + ">, not <Configuration>", 0);
  }
  JobConfig job;
  if (auto v = root->attributes.find("version"); v != root->attributes.end()) job.version = number<int>(v->second, "version");
  job.scan_mode = optional_number<int>(*root, "Setup/ScanMode");
  job.trigger_source = optional_number<int>(*root, "Setup/Trigger/Source");
  job.frame_rate_hz = optional_number<double>(*root, "Setup/Trigger/FrameRate");
  job.ethernet_protocol = optional_number<int>(*root, "Output/Ethernet/Protocol");
  job.profile_outputs = id_list(*root, "Output/Ethernet/Profiles");
  job.surface_outputs = id_list(*root, "Output/Ethernet/Surfaces");
  return job;
}

const char* scan_mode_name(int mode) {
  switch (mode) {
    case 0: return "Video";
    case 1: return "Range";
    case 2: return "Profile";
    case 3: return "Surface";
  }
  return "unknown";
}

const char* trigger_source_name(int source) {
  switch (source) {
    case 0: return "Time";
    case 1: return "Encoder";
    case 2: return "Input";
    case 3: return "Software";
  }
  return "unknown";
}

const char* ethernet_protocol_name(int protocol) {
  switch (protocol) {
    case 0: return "Gocator";
    case 1: return "Modbus";
    case 2: return "EtherNet/IP";
    case 3: return "ASCII";
    case 4: return "Profinet";
  }
  return "unknown";
}

std::string describe_job_output(const JobConfig& job) {
  std::string out = "Ethernet output: protocol ";
  out += job.ethernet_protocol ? ethernet_protocol_name(*job.ethernet_protocol) : "not set";
  out += ", Profiles " + list_text(job.profile_outputs) + ", Surfaces " + list_text(job.surface_outputs);
  out += "; scan mode ";
  out += job.scan_mode ? scan_mode_name(*job.scan_mode) : "not set";
  return out;
}

std::vector<std::string> job_problems(const JobConfig& job) {
  std::vector<std::string> problems;
  auto with_value = [](const char* name, int v) { return std::string(name) + " (" + std::to_string(v) + ")"; };
  if (job.version && *job.version != kConfigSchemaVersion) {
    problems.push_back("the job's schema version is " + std::to_string(*job.version) + ", GoSDK 6 reads version " +
                       std::to_string(kConfigSchemaVersion) + ": use firmware that matches protocol 101");
  }
  if (job.scan_mode != static_cast<int>(ScanMode::profile)) {
    problems.push_back("scan mode is " +
                       (job.scan_mode ? with_value(scan_mode_name(*job.scan_mode), *job.scan_mode) : "not set") +
                       ": set Scan Mode to Profile in the job");
  }
  if (job.ethernet_protocol != static_cast<int>(EthernetProtocol::gocator)) {
    problems.push_back("Ethernet output protocol is " +
                       (job.ethernet_protocol ? with_value(ethernet_protocol_name(*job.ethernet_protocol), *job.ethernet_protocol)
                                              : "not set") +
                       ": set Output > Ethernet > Protocol to Gocator");
  }
  if (job.profile_outputs.empty()) {
    problems.push_back("no profile is selected for Ethernet output (Output/Ethernet/Profiles is empty): select the "
                       "Profile (Top) output in Output > Ethernet");
  }
  if (job.trigger_source != static_cast<int>(TriggerSource::time) &&
      job.trigger_source != static_cast<int>(TriggerSource::software)) {
    problems.push_back(
        "trigger source is " +
        (job.trigger_source ? with_value(trigger_source_name(*job.trigger_source), *job.trigger_source) : "not set") +
        ": set Trigger > Source to Time (free running) or Software (handeye triggers each frame)");
  }
  return problems;
}

std::optional<std::string> trigger_mismatch(const JobConfig& job, TriggerMode mode) {
  if (!job.trigger_source) return std::nullopt;
  const int wanted = static_cast<int>(mode == TriggerMode::software ? TriggerSource::software : TriggerSource::time);
  if (*job.trigger_source == wanted) return std::nullopt;
  return std::string("the job's trigger source is ") + trigger_source_name(*job.trigger_source) + " (" +
         std::to_string(*job.trigger_source) + ") but the capture is " +
         (mode == TriggerMode::software ? "software-triggered" : "free running") + ": set Trigger > Source to " +
         trigger_source_name(wanted) + " in the job, or capture with the other trigger mode";
}

std::string encode_job_config(const JobConfig& job) {
  // The structure of a Gocator 2300 live job as GoSDK reads it (GoSetup_ReadConfig,
  // GoOutput_Read, GoEthernet_Read); only the elements that matter here carry real values.
  std::string x;
  x += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x += "<Configuration version=\"" + std::to_string(job.version.value_or(kConfigSchemaVersion)) + "\">\n";
  x += "  <Setup>\n";
  x += "    <TemperatureSafetyEnabled used=\"0\">0</TemperatureSafetyEnabled>\n";
  x += "    <ScanMode options=\"0,2,3\">" + std::to_string(job.scan_mode.value_or(2)) + "</ScanMode>\n";
  x += "    <UniformSpacingEnabled used=\"1\" value=\"1\">1</UniformSpacingEnabled>\n";
  x += "    <IntensityEnabled used=\"1\" value=\"0\">0</IntensityEnabled>\n";
  x += "    <OcclusionReductionEnabled used=\"1\" value=\"1\">1</OcclusionReductionEnabled>\n";
  x += "    <Trigger>\n";
  x += "      <Source options=\"0,1,2,3\">" + std::to_string(job.trigger_source.value_or(0)) + "</Source>\n";
  x += "      <Units options=\"0,1\">0</Units>\n";
  char rate[32];
  std::snprintf(rate, sizeof rate, "%.6g", job.frame_rate_hz.value_or(200.0));
  x += "      <FrameRate min=\"10\" max=\"5000\">" + std::string(rate) + "</FrameRate>\n";
  x += "      <EncoderSpacing min=\"0.001\" max=\"1000\">1</EncoderSpacing>\n";
  x += "      <Delay>0</Delay>\n";
  x += "      <GateEnabled used=\"0\" value=\"0\">0</GateEnabled>\n";
  x += "    </Trigger>\n";
  x += "    <Devices>\n";
  x += "      <Device role=\"0\">\n";
  x += "        <XSpacingCount>1280</XSpacingCount>\n";
  x += "        <FrontCamera><X>0</X><Y>0</Y><Width>1280</Width><Height>1024</Height></FrontCamera>\n";
  x += "      </Device>\n";
  x += "    </Devices>\n";
  x += "  </Setup>\n";
  x += "  <Tools options=\"\"/>\n";
  x += "  <Output>\n";
  x += "    <Ethernet>\n";
  x += "      <Protocol>" + std::to_string(job.ethernet_protocol.value_or(0)) + "</Protocol>\n";
  x += "      <Videos options=\"0\"></Videos>\n";
  x += "      <Ranges options=\"\"></Ranges>\n";
  x += "      <Profiles options=\"0\">" + csv(job.profile_outputs) + "</Profiles>\n";
  x += "      <Surfaces options=\"0\">" + csv(job.surface_outputs) + "</Surfaces>\n";
  x += "      <ProfileIntensities options=\"0\"></ProfileIntensities>\n";
  x += "      <Measurements options=\"\"></Measurements>\n";
  x += "    </Ethernet>\n";
  x += "    <Serial/>\n";
  x += "    <Analog/>\n";
  x += "    <Digital0/>\n";
  x += "    <Digital1/>\n";
  x += "  </Output>\n";
  x += "</Configuration>\n";
  return x;
}

std::string encode_live_transform() {
  // GoSensor_ReadTransform / GoTransform_Read: version 100, encoder resolution, speed, and per
  // device the sensor's offset and angles (identity: the sensor frame is the system frame).
  return "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
         "<Transform version=\"" +
         std::to_string(kTransformSchemaVersion) +
         "\">\n"
         "  <EncoderResolution>1</EncoderResolution>\n"
         "  <Speed>100</Speed>\n"
         "  <Devices>\n"
         "    <Device role=\"0\"><X>0</X><Y>0</Y><Z>0</Z><XAngle>0</XAngle><YAngle>0</YAngle><ZAngle>0</ZAngle></Device>\n"
         "  </Devices>\n"
         "</Transform>\n";
}

}  // namespace handeye::gocator
