// report.md of an evaluation, generated from its results.json alone (msvs-lab eval writes both;
// msvs-lab report DIR regenerates the report from DIR/results.json).
#pragma once

#include <nlohmann/json.hpp>

#include <string>

#include "msvs/hal/status.hpp"

namespace msvs::lab {

// The report's text for the results J (the schema of eval_results.hpp and run_eval's setup block).
Result<std::string> format_report(const nlohmann::json& J);

// DIR/results.json -> DIR/report.md.
int run_report(const std::string& dir);

}  // namespace msvs::lab
