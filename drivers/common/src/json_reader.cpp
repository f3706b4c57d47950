#include "handeye/common/json_reader.h"

#include "handeye/common/bounded_file.h"

#include <algorithm>
#include <cmath>

namespace handeye {
namespace {

const nlohmann::json& empty_object() {
  static const nlohmann::json empty = nlohmann::json::object();
  return empty;
}

template <class T>
std::string range_text(T min, T max) {
  return "expected a value in [" + std::to_string(min) + ", " + std::to_string(max) + "]";
}

}  // namespace

std::string json_type_name(const nlohmann::json& value) {
  switch (value.type()) {
    case nlohmann::json::value_t::null:
      return "null";
    case nlohmann::json::value_t::boolean:
      return "a boolean";
    case nlohmann::json::value_t::string:
      return "a string";
    case nlohmann::json::value_t::array:
      return "an array";
    case nlohmann::json::value_t::object:
      return "an object";
    case nlohmann::json::value_t::number_float:
    case nlohmann::json::value_t::number_integer:
    case nlohmann::json::value_t::number_unsigned:
      return "a number";
    default:
      return "an unsupported value";
  }
}

JsonObjectReader::JsonObjectReader(const nlohmann::json& json, std::string path) : json_(json), path_(std::move(path)) {
  if (!json_.is_object()) throw JsonError(path_, "expected an object, got " + json_type_name(json_));
}

std::string JsonObjectReader::path_of(std::string_view key) const {
  return path_.empty() ? std::string(key) : path_ + "." + std::string(key);
}

bool JsonObjectReader::has(std::string_view key) const {
  return json_.contains(key);
}

const nlohmann::json* JsonObjectReader::find(std::string_view key) {
  seen_.emplace(key);
  auto it = json_.find(key);
  return it == json_.end() ? nullptr : &*it;
}

void JsonObjectReader::read(std::string_view key, double& out, double min, double max) {
  const auto* v = find(key);
  if (v == nullptr) return;
  if (!v->is_number()) throw JsonError(path_of(key), "expected a number, got " + json_type_name(*v));
  const double value = v->get<double>();
  if (!std::isfinite(value) || value < min || value > max) {
    throw JsonError(path_of(key), "expected a number in [" + std::to_string(min) + ", " + std::to_string(max) +
                                      "], got " + v->dump());
  }
  out = value;
}

void JsonObjectReader::read(std::string_view key, int& out, int min, int max) {
  const auto* v = find(key);
  if (v == nullptr) return;
  if (!v->is_number_integer()) throw JsonError(path_of(key), "expected an integer, got " + v->dump());
  const auto value = v->get<long long>();
  if (value < min || value > max) throw JsonError(path_of(key), range_text(min, max) + ", got " + v->dump());
  out = static_cast<int>(value);
}

void JsonObjectReader::read(std::string_view key, std::uint16_t& out, std::uint16_t min, std::uint16_t max) {
  int value = out;
  read(key, value, min, max);
  out = static_cast<std::uint16_t>(value);
}

void JsonObjectReader::read(std::string_view key, std::size_t& out, std::size_t min, std::size_t max) {
  const auto* v = find(key);
  if (v == nullptr) return;
  if (!v->is_number_integer() || (v->is_number_integer() && !v->is_number_unsigned() && v->get<long long>() < 0)) {
    throw JsonError(path_of(key), "expected a non-negative integer, got " + v->dump());
  }
  const auto value = v->get<std::uint64_t>();
  if (value < min || value > max) throw JsonError(path_of(key), range_text(min, max) + ", got " + v->dump());
  out = static_cast<std::size_t>(value);
}

void JsonObjectReader::read(std::string_view key, bool& out) {
  const auto* v = find(key);
  if (v == nullptr) return;
  if (!v->is_boolean()) throw JsonError(path_of(key), "expected true or false, got " + json_type_name(*v));
  out = v->get<bool>();
}

void JsonObjectReader::read(std::string_view key, std::string& out) {
  const auto* v = find(key);
  if (v == nullptr) return;
  if (!v->is_string()) throw JsonError(path_of(key), "expected a string, got " + json_type_name(*v));
  out = v->get<std::string>();
}

void JsonObjectReader::read_choice(std::string_view key, std::string& out, const std::vector<std::string>& choices) {
  std::string value = out;
  read(key, value);
  for (const auto& c : choices) {
    if (c == value) {
      out = value;
      return;
    }
  }
  std::string list;
  for (const auto& c : choices) list += (list.empty() ? "" : ", ") + ("\"" + c + "\"");
  throw JsonError(path_of(key), "expected one of " + list + ", got \"" + value + "\"");
}

void JsonObjectReader::read_numbers(std::string_view key, double* out, std::size_t n) {
  const auto* v = find(key);
  if (v == nullptr) return;
  if (!v->is_array()) throw JsonError(path_of(key), "expected an array of " + std::to_string(n) + " numbers");
  if (v->size() != n) {
    throw JsonError(path_of(key), "expected " + std::to_string(n) + " numbers, got " + std::to_string(v->size()));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const auto& e = (*v)[i];
    const std::string where = path_of(key) + "[" + std::to_string(i) + "]";
    if (!e.is_number()) throw JsonError(where, "expected a number, got " + json_type_name(e));
    const double value = e.get<double>();
    if (!std::isfinite(value)) throw JsonError(where, "expected a finite number");
    out[i] = value;
  }
}

JsonObjectReader JsonObjectReader::object(std::string_view key) {
  const auto* v = find(key);
  if (v == nullptr) return JsonObjectReader(empty_object(), path_of(key));
  return JsonObjectReader(*v, path_of(key));
}

std::vector<JsonObjectReader> JsonObjectReader::objects(std::string_view key) {
  std::vector<JsonObjectReader> out;
  const auto* v = find(key);
  if (v == nullptr) return out;
  if (!v->is_array()) throw JsonError(path_of(key), "expected an array of objects, got " + json_type_name(*v));
  for (std::size_t i = 0; i < v->size(); ++i) out.emplace_back((*v)[i], path_of(key) + "[" + std::to_string(i) + "]");
  return out;
}

void JsonObjectReader::finish() const {
  for (auto it = json_.begin(); it != json_.end(); ++it) {
    if (!seen_.contains(it.key())) throw JsonError(path_of(it.key()), "unknown key");
  }
}

void read_pose_fields(JsonObjectReader& reader, Pose& pose, bool required) {
  for (const char* key : {"position_mm", "quaternion"}) {
    if (required && !reader.has(key)) throw JsonError(reader.path_of(key), "missing");
  }
  reader.read("position_mm", pose.position_mm);
  reader.read("quaternion", pose.quaternion);
  if (const auto problem = unit_quaternion_problem(pose.quaternion); !problem.empty()) {
    throw JsonError(reader.path_of("quaternion"), problem + " (ABB order [q1 q2 q3 q4], q1 the scalar part)");
  }
  pose = normalized(pose, reader.path_of("quaternion"));
}

nlohmann::json parse_json_text(const std::string& text, const std::string& path) {
  try {
    return nlohmann::json::parse(text, nullptr, true, /*ignore_comments=*/true);
  } catch (const nlohmann::json::parse_error& e) {
    // e.byte is the 1-based offset of the byte that ended the parse.
    const std::size_t end = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    std::size_t line = 1, column = 1;
    for (std::size_t i = 0; i < end; ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    throw JsonError(path, "not valid JSON at line " + std::to_string(line) + ", column " + std::to_string(column));
  } catch (const nlohmann::json::exception&) {  // out_of_range for 1e999
    throw JsonError(path, "not valid JSON: number overflow (a number out of range)");
  }
}

nlohmann::json read_json_file(const std::filesystem::path& file, const std::string& what, std::size_t max_bytes) {
  std::string text;
  try {
    text = read_regular_file(file, max_bytes, what);
  } catch (const InputError& e) {
    // "<file>: <problem>" as the JsonError of that path.
    throw JsonError(file.string(), std::string(e.what()).substr(file.string().size() + 2));
  }
  return parse_json_text(text, file.string());
}

JsonError in_file(const JsonError& error, const std::filesystem::path& file) {
  const std::string what = error.what();
  if (error.path().empty()) return JsonError(file.string(), what);
  return JsonError(file.string() + ": " + error.path(), what.substr(error.path().size() + 2));
}

}  // namespace handeye
