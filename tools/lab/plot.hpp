// Convergence figures with OpenCV drawing (host only): the panels of the paper's convergence plots.
#pragma once

#include <limits>
#include <string>
#include <vector>

#include "msvs/hal/status.hpp"
#include "sim_runner.hpp"

namespace msvs::lab {

struct Series {
  std::string label;
  std::vector<double> y;
};
struct Panel {
  std::string title;
  std::vector<Series> series;
  bool log_y = false;
  // A fixed y range (e.g. 0..1 for a rate); NaN: from the data.
  double y_min = std::numeric_limits<double>::quiet_NaN();
  double y_max = std::numeric_limits<double>::quiet_NaN();
};

// Panels stacked vertically, x = the sample index (named by x_label).
Status plot_panels(const std::string& path, const std::vector<Panel>& panels, const std::string& title,
                   const std::string& x_label = "iteration");

// Translation error (mm), rotation error (deg, theta-u), photometric RMSE, camera velocity.
Status plot_sim(const SimResult& r, const std::string& path);

}  // namespace msvs::lab
