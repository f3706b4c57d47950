#include "handeye/check/check_report.h"

#include <fmt/format.h>

#include <algorithm>

namespace handeye::check {

const char* to_string(Verdict verdict) {
  switch (verdict) {
    case Verdict::pass:
      return "pass";
    case Verdict::warn:
      return "warn";
    case Verdict::fail:
      return "fail";
    case Verdict::skipped:
      return "skipped";
  }
  return "?";
}

bool CheckReport::passed() const {
  return std::none_of(lines.begin(), lines.end(), [](const CheckLine& l) { return l.verdict == Verdict::fail; });
}

void CheckReport::pass(std::string name, std::string found) {
  lines.push_back({std::move(name), Verdict::pass, std::move(found), {}});
}
void CheckReport::warn(std::string name, std::string found, std::string change) {
  lines.push_back({std::move(name), Verdict::warn, std::move(found), std::move(change)});
}
void CheckReport::fail(std::string name, std::string found, std::string change) {
  lines.push_back({std::move(name), Verdict::fail, std::move(found), std::move(change)});
}
void CheckReport::skip(std::string name, std::string why) {
  lines.push_back({std::move(name), Verdict::skipped, std::move(why), {}});
}

const CheckLine* CheckReport::find(const std::string& name) const {
  const auto it = std::find_if(lines.begin(), lines.end(), [&](const CheckLine& l) { return l.name == name; });
  return it == lines.end() ? nullptr : &*it;
}

CheckLine* CheckReport::find(const std::string& name) {
  return const_cast<CheckLine*>(static_cast<const CheckReport&>(*this).find(name));
}

std::string format_table(const CheckReport& report) {
  std::size_t width = 4;
  for (const auto& l : report.lines) width = std::max(width, l.name.size());
  std::string out = fmt::format("check of the {}\n", report.device);
  for (const auto& l : report.lines) {
    std::string tag = to_string(l.verdict);
    std::transform(tag.begin(), tag.end(), tag.begin(),
                   [](unsigned char c) { return static_cast<char>(std::toupper(c)); });
    out += fmt::format("{:<7} {:<{}}  {}\n", tag, l.name, width, l.found);
    if (!l.change.empty()) out += fmt::format("{:<7} {:<{}}  -> {}\n", "", "", width, l.change);
  }
  const auto failed = std::count_if(report.lines.begin(), report.lines.end(),
                                    [](const CheckLine& l) { return l.verdict == Verdict::fail; });
  out += failed == 0 ? std::string("all checks passed\n") : fmt::format("{} check(s) failed\n", failed);
  return out;
}

nlohmann::json to_json(const CheckReport& report) {
  nlohmann::json lines = nlohmann::json::array();
  for (const auto& l : report.lines) {
    lines.push_back({{"name", l.name}, {"verdict", to_string(l.verdict)}, {"found", l.found}, {"change", l.change}});
  }
  return {{"device", report.device}, {"passed", report.passed()}, {"lines", std::move(lines)}};
}

}  // namespace handeye::check
