#pragma once
// Reads a JSON object into typed fields with a path for every error, refusing unknown keys:
//   robot.workspace.min[2]: expected a number
// Missing keys keep the value already in the destination (the defaults). Used for the
// configuration file; anything else that reads user JSON into structs should use it too.
#include "handeye/common/errors.h"
#include "handeye/common/pose.h"

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace handeye {

// Bad user JSON: `path` is the key path of the offending value ("robot.workspace.min[2]").
class JsonError : public InputError {
 public:
  JsonError(std::string path, const std::string& message)
      : InputError(path.empty() ? message : path + ": " + message), path_(std::move(path)) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

class JsonObjectReader {
 public:
  // `json` must outlive the reader. Throws JsonError unless it is an object.
  JsonObjectReader(const nlohmann::json& json, std::string path);

  bool has(std::string_view key) const;

  void read(std::string_view key, double& out, double min = -std::numeric_limits<double>::infinity(),
            double max = std::numeric_limits<double>::infinity());
  void read(std::string_view key, int& out, int min = std::numeric_limits<int>::min(),
            int max = std::numeric_limits<int>::max());
  void read(std::string_view key, std::uint16_t& out, std::uint16_t min = 0, std::uint16_t max = 65535);
  void read(std::string_view key, std::size_t& out, std::size_t min = 0,
            std::size_t max = std::numeric_limits<std::size_t>::max());
  void read(std::string_view key, bool& out);
  void read(std::string_view key, std::string& out);
  // A string that must be one of `choices`.
  void read_choice(std::string_view key, std::string& out, const std::vector<std::string>& choices);
  template <std::size_t N>
  void read(std::string_view key, std::array<double, N>& out) {
    read_numbers(key, out.data(), N);
  }

  // A nested object; if the key is missing, a reader over an empty object (defaults stay).
  JsonObjectReader object(std::string_view key);
  // An array of objects, a reader over each (its path "key[i]"); none if the key is missing.
  std::vector<JsonObjectReader> objects(std::string_view key);

  // Throws for the first key that was never asked for.
  void finish() const;

  std::string path_of(std::string_view key) const;

 private:
  const nlohmann::json* find(std::string_view key);
  void read_numbers(std::string_view key, double* out, std::size_t n);

  const nlohmann::json& json_;
  std::string path_;
  std::set<std::string, std::less<>> seen_;
};

// The "position_mm" and "quaternion" keys of `reader` into `pose`: the quaternion must be a unit
// quaternion (pose.h) and is normalised; errors name the key path. With `required` false, missing
// keys keep what `pose` held (the defaults).
void read_pose_fields(JsonObjectReader& reader, Pose& pose, bool required = true);

// "expected a number" style name of a JSON value's type, for messages.
std::string json_type_name(const nlohmann::json& value);

// The largest JSON file read by default: a dataset of many poses with every profile point is tens
// of MB.
inline constexpr std::size_t kMaxJsonFileBytes = std::size_t{256} << 20;

// Parses JSON text (comments allowed). A syntax error is a JsonError at `path` giving the line
// and column only: nlohmann's own message quotes the bytes it last read, and the text may be a
// file its sender may not see.
nlohmann::json parse_json_text(const std::string& text, const std::string& path);

// Reads a JSON file (comments allowed): a regular file of at most max_bytes (bounded_file.h).
// `what` names the file in errors: "cannot open the configuration file". Throws JsonError with
// the file name as the path.
nlohmann::json read_json_file(const std::filesystem::path& file, const std::string& what,
                              std::size_t max_bytes = kMaxJsonFileBytes);

// The same error with the file name in front of its key path: "f.json: robot.port: ...".
JsonError in_file(const JsonError& error, const std::filesystem::path& file);

// read_json_file, then parse(json); a JsonError of parse comes back prefixed with the file name.
template <class Parse>
auto parse_json_file(const std::filesystem::path& file, const std::string& what, Parse parse,
                     std::size_t max_bytes = kMaxJsonFileBytes) {
  const nlohmann::json json = read_json_file(file, what, max_bytes);
  try {
    return parse(json);
  } catch (const JsonError& e) {
    throw in_file(e, file);
  }
}

}  // namespace handeye
