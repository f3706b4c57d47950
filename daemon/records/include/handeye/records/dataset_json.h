#pragma once
// The dataset and result files of a calibration (docs/dataset-format.md), to and from the calib
// structs. Every error names the pose index and the field:
//   poses[3].flange.quaternion: norm 1.0200 differs from 1 by more than 0.001
#include "handeye/calib/calibration.h"
#include "handeye/calib/dataset.h"
#include "handeye/calib/verify.h"
#include "handeye/common/json_reader.h"
#include "handeye/records/transform_formats.h"  // rapid_tooldata: the result's "rapid_tooldata"

#include <nlohmann/json.hpp>

#include <filesystem>
#include <string>
#include <string_view>

namespace handeye {

// Throws JsonError naming the path of the offending field.
calib::Dataset parse_dataset(const nlohmann::json& json);
// Throws JsonError; I/O and syntax errors carry the file name as their path.
calib::Dataset load_dataset_file(const std::filesystem::path& file);
nlohmann::json dataset_to_json(const calib::Dataset& dataset);
// A dataset's JSON as a file holds it: one top-level key per line and one pose per line (a
// diff or grep finds a pose; an indented dump puts every number on a line of its own, 4.3 million
// lines and 5 MB for a run of 15 poses). Any JSON object is written the same way.
std::string dataset_text(const nlohmann::json& dataset);

// The solved result (status ok) in the format of `handeye solve`.
// `load`: the sensor's mass and centre of gravity for the result's "rapid_tooldata" (robot.tool_load;
// unset: the placeholder load, and "rapid_tooldata_note" says so).
nlohmann::json result_to_json(const calib::CalibrationResult& result, const ToolLoad& load = {});
// The X of a result (its "hand_eye": position_mm, quaternion); throws JsonError naming the field.
Eigen::Isometry3d hand_eye_from_result(const nlohmann::json& result);
// A refusal: {"status": "degenerate", "reason": "..."} plus what is known per pose.
nlohmann::json failure_to_json(const calib::CalibrationResult& result);

// A verify's verdict (calib::verify) as the result.json of a verify run.
nlohmann::json verify_result_to_json(const calib::VerifyResult& result);

// Which sensor frame the numbers use.
extern const char* const kSensorFrameNote;

}  // namespace handeye
