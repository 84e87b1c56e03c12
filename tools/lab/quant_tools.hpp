// msvs-lab calibrate / quant-report (fixed-point encoder tools).
#pragma once

#include <string>

namespace msvs::lab {

struct CalibrateOptions {
  std::string weights;
  std::string out;
  int size = 512;
};
int run_calibrate(const CalibrateOptions& o);

struct QuantReportOptions {
  std::string weights;
  std::string json;
  int size = 256;
};
int run_quant_report(const QuantReportOptions& o);

}  // namespace msvs::lab
