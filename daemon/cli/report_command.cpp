// `handeye report RUN_DIR|RESULT.json [-o FILE]`: the run report (one self-contained HTML file) of a
// run directory (result.json, and dataset.json and run.json when there) or of a result file alone
// (then without the profile and pose-set plots). No daemon: the files are read here.

#include "command.h"
#include "handeye/common/json_reader.h"
#include "handeye/io/atomic_file.h"
#include "handeye/io/config.h"
#include "handeye/records/dataset_json.h"
#include "handeye/report/run_report.h"

#include <filesystem>
#include <iostream>
#include <string>

namespace handeye::cli {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

struct ReportArgs {
  std::string source;
  std::string output = "report.html";
};

report::RunReportInput load_input(const fs::path& source) {
  report::RunReportInput in;
  fs::path result_file = source;
  if (fs::is_directory(source)) {
    result_file = source / "result.json";
    fs::path dir = fs::absolute(source).lexically_normal();
    if (dir.filename().empty()) dir = dir.parent_path();  // "runs/X/"
    in.title = "run " + dir.filename().string();
    if (fs::exists(source / "run.json")) in.run = read_json_file(source / "run.json", "cannot open the run record");
    if (fs::exists(source / "dataset.json")) {
      const json dataset = read_json_file(source / "dataset.json", "cannot open the dataset");
      in.dataset = parse_json_file(source / "dataset.json", "cannot open the dataset", parse_dataset);
      // The load the run had: its configuration's robot.tool_load.
      if (dataset.contains("meta") && dataset["meta"].contains("configuration"))
        in.load = tool_load_of(dataset["meta"]["configuration"]);
    }
  } else {
    in.title = source.filename().string();
  }
  in.result = read_json_file(result_file, "cannot open the result");
  if (!in.result.is_object()) throw JsonError(result_file.string(), "expected a result object");
  if (in.result.contains("verdict") || (in.run.is_object() && in.run.value("kind", "") == "verify")) {
    throw JsonError(result_file.string(), "a verify run's result: the report is of a calibration");
  }
  if (!in.result.contains("status") || !in.result["status"].is_string()) {
    throw JsonError(result_file.string() + ": status", "missing: not a calibration result of handeye");
  }
  return in;
}

}  // namespace

void add_report_command(CLI::App& root, Runner& selected) {
  auto args = std::make_shared<ReportArgs>();
  auto* cmd = root.add_subcommand(
      "report", "Write the run report: one HTML file with plots, the verdict and the result in every format");
  cmd->add_option("SOURCE", args->source, "a run directory (result.json, dataset.json, run.json) or a result.json")
      ->required();
  cmd->add_option("-o,--output", args->output, "the HTML file to write")->capture_default_str();
  cmd->callback([args, &selected] {
    selected = [args] {
      report::RunReportInput in;
      try {
        in = load_input(args->source);
      } catch (const JsonError& e) {
        std::cerr << "handeye report: " << e.what() << "\n";
        return static_cast<int>(kUsage);
      }
      std::string html;
      try {
        html = report::run_report_html(in);
      } catch (const nlohmann::json::exception& e) {  // a hand-edited file with a field of another type
        std::cerr << "handeye report: " << args->source
                  << ": a field of the result has an unexpected type: " << e.what() << "\n";
        return static_cast<int>(kUsage);
      }
      write_file_atomically(args->output, html);
      std::cout << "report: " << args->output << "\n";
      return static_cast<int>(kOk);
    };
  });
}

}  // namespace handeye::cli
