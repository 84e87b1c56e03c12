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
  // Labels of the sample indices (a sweep's levels); empty: the index itself.
  std::vector<std::string> x_ticks{};
};

// Panels stacked vertically, x = the sample index (named by x_label). A log axis is ticked at the
// decades (1, 10, 100), with 2 and 5 between them when the data spans less than two; the legend sits
// right of the plot area, never over the data.
Status plot_panels(const std::string& path, const std::vector<Panel>& panels, const std::string& title,
                   const std::string& x_label = "iteration");

// Translation error (mm), rotation error (deg, theta-u), photometric RMSE, camera velocity.
Status plot_sim(const SimResult& r, const std::string& path);

}  // namespace msvs::lab
