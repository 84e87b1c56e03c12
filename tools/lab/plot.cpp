#include "plot.hpp"

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace msvs::lab {
namespace {

const cv::Scalar kColours[] = {{200, 60, 30},  {40, 150, 40},  {30, 60, 210},
                               {160, 40, 160}, {20, 150, 170}, {90, 90, 90}};

std::string fmt(double v) {
  char b[32];
  if (v != 0 && (std::abs(v) < 1e-3 || std::abs(v) >= 1e5)) {
    std::snprintf(b, sizeof b, "%.0e", v);
  } else {
    std::snprintf(b, sizeof b, "%.3g", v);
  }
  return b;
}

void draw_panel(cv::Mat& img, const cv::Rect& area, const Panel& p) {
  const int left = 90;
  const int right = 150;
  const int top = 28;
  const int bottom = 30;
  const cv::Rect plot(area.x + left, area.y + top, area.width - left - right, area.height - top - bottom);
  cv::rectangle(img, plot, {0, 0, 0}, 1);
  cv::putText(img, p.title, {area.x + left, area.y + 20}, cv::FONT_HERSHEY_SIMPLEX, 0.55, {0, 0, 0}, 1, cv::LINE_AA);
  std::size_t n = 0;
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  auto tr = [&](double v) { return p.log_y ? std::log10(std::max(v, 1e-12)) : v; };
  for (const auto& s : p.series) {
    n = std::max(n, s.y.size());
    for (const double v : s.y) {
      if (!std::isfinite(v)) continue;
      lo = std::min(lo, tr(v));
      hi = std::max(hi, tr(v));
    }
  }
  if (n < 2 || !(hi >= lo)) return;
  if (hi - lo < 1e-12) {
    hi += 1;
    lo -= 1;
  }
  const double pad = 0.05 * (hi - lo);
  lo -= pad;
  hi += pad;
  const bool fixed = !p.log_y && std::isfinite(p.y_min) && std::isfinite(p.y_max) && p.y_max > p.y_min;
  if (fixed) {
    const double fpad = 0.04 * (p.y_max - p.y_min);
    lo = p.y_min - fpad;
    hi = p.y_max + fpad;
  }
  auto X = [&](std::size_t i) {
    return plot.x + static_cast<int>(std::lround(static_cast<double>(i) * plot.width / static_cast<double>(n - 1)));
  };
  auto Y = [&](double v) {
    return plot.y + plot.height - static_cast<int>(std::lround((tr(v) - lo) / (hi - lo) * plot.height));
  };
  // Grid and tick labels: a log axis at its decades, a fixed range at its quarters, otherwise at
  // quarters of the data's range.
  auto tick = [&](double label_value, int y) {
    cv::line(img, {plot.x, y}, {plot.x + plot.width, y}, {225, 225, 225}, 1);
    cv::putText(img, fmt(label_value), {area.x + 5, y + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1, cv::LINE_AA);
  };
  if (p.log_y) {
    const bool fine = hi - lo < 2;
    for (int d = static_cast<int>(std::floor(lo)); d <= static_cast<int>(std::ceil(hi)); ++d)
      for (const double m : {1.0, 2.0, 5.0}) {
        if (m != 1.0 && !fine) continue;
        const double v = m * std::pow(10.0, d);
        if (std::log10(v) >= lo && std::log10(v) <= hi) tick(v, Y(v));
      }
  } else {
    const double tlo = fixed ? p.y_min : lo, thi = fixed ? p.y_max : hi;
    for (int k = 0; k <= 4; ++k) {
      const double t = tlo + (thi - tlo) * k / 4.0;
      tick(t, fixed ? Y(t) : plot.y + plot.height - plot.height * k / 4);
    }
  }
  if (!p.log_y && lo < 0 && hi > 0) cv::line(img, {plot.x, Y(0)}, {plot.x + plot.width, Y(0)}, {150, 150, 150}, 1);
  if (p.x_ticks.size() == n) {
    for (std::size_t i = 0; i < n; ++i) {
      int base = 0;
      const cv::Size sz = cv::getTextSize(p.x_ticks[i], cv::FONT_HERSHEY_SIMPLEX, 0.4, 1, &base);
      const int x = std::clamp(X(i) - sz.width / 2, area.x + 2, area.x + area.width - sz.width - 2);
      cv::putText(img, p.x_ticks[i], {x, plot.y + plot.height + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {0, 0, 0}, 1,
                  cv::LINE_AA);
    }
  } else {
    const int xt = n <= 6 ? static_cast<int>(n) - 1 : 5;  // every index when there are few
    for (int k = 0; k <= xt; ++k) {
      const auto i = static_cast<std::size_t>(std::lround(static_cast<double>(n - 1) * k / xt));
      cv::putText(img, std::to_string(i), {X(i) - 10, plot.y + plot.height + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4,
                  {0, 0, 0}, 1, cv::LINE_AA);
    }
  }
  for (std::size_t s = 0; s < p.series.size(); ++s) {
    const auto& ser = p.series[s];
    std::vector<cv::Point> pts;
    for (std::size_t i = 0; i < ser.y.size(); ++i)
      if (std::isfinite(ser.y[i])) pts.emplace_back(X(i), Y(ser.y[i]));
    const cv::Scalar c = kColours[s % 6];
    cv::polylines(img, pts, false, c, 2, cv::LINE_AA);
    // Few samples (sweeps): a marker per point, smaller for each later series, so series that
    // coincide stay visible as concentric rings.
    if (n <= 20)
      for (const cv::Point& q : pts) cv::circle(img, q, std::max(2, 8 - 2 * static_cast<int>(s)), c, 2, cv::LINE_AA);
    const int ly = plot.y + 18 + 20 * static_cast<int>(s);
    cv::line(img, {plot.x + plot.width + 12, ly - 4}, {plot.x + plot.width + 36, ly - 4}, c, 2);
    cv::putText(img, ser.label, {plot.x + plot.width + 42, ly}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1,
                cv::LINE_AA);
  }
}

}  // namespace

Status plot_panels(const std::string& path, const std::vector<Panel>& panels, const std::string& title,
                   const std::string& x_label) {
  const int W = 900;
  const int ph = 230;
  cv::Mat img(60 + ph * static_cast<int>(panels.size()), W, CV_8UC3, cv::Scalar(255, 255, 255));
  cv::putText(img, title, {20, 26}, cv::FONT_HERSHEY_SIMPLEX, 0.6, {0, 0, 0}, 1, cv::LINE_AA);
  for (std::size_t i = 0; i < panels.size(); ++i) draw_panel(img, {0, 40 + ph * static_cast<int>(i), W, ph}, panels[i]);
  cv::putText(img, x_label, {W / 2 - 30, img.rows - 6}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
  if (!cv::imwrite(path, img)) return bad_input(path + ": cannot write PNG");
  return ok_status();
}

Status plot_sim(const SimResult& r, const std::string& path) {
  Panel t{"translation error (mm)", {{"tx", {}}, {"ty", {}}, {"tz", {}}}, false};
  Panel rot{"rotation error (deg, theta-u)", {{"rx", {}}, {"ry", {}}, {"rz", {}}}, false};
  Panel ph{"photometric RMSE (fused-image intensity, log)", {{"rmse", {}}}, true};
  Panel v{
      "camera velocity (m/s, rad/s)", {{"vx", {}}, {"vy", {}}, {"vz", {}}, {"wx", {}}, {"wy", {}}, {"wz", {}}}, false};
  for (const auto& it : r.history) {
    for (int k = 0; k < 3; ++k) {
      t.series[static_cast<std::size_t>(k)].y.push_back(it.t_err(k) * 1000);
      rot.series[static_cast<std::size_t>(k)].y.push_back(it.tu_err(k));
    }
    ph.series[0].y.push_back(it.rmse);
    for (int k = 0; k < 6; ++k) v.series[static_cast<std::size_t>(k)].y.push_back(it.velocity(k));
  }
  char title[256];
  std::snprintf(title, sizeof title, "%s / %s / law %s: %s after %d iterations, final %.3f mm %.4f deg",
                r.scenario.c_str(), r.fusion.c_str(), r.law.c_str(), r.converged ? "converged" : "not converged",
                r.iterations, r.final_translation_error_m * 1000, r.final_rotation_error_deg);
  return plot_panels(path, {t, rot, ph, v}, title);
}

}  // namespace msvs::lab
