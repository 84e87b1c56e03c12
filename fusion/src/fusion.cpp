#include "msvs/fusion/fusion.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "msvs/fusion/gradient.hpp"

namespace msvs {

namespace {
bool is_valid(const Mask* m, std::size_t i) { return m == nullptr || m->data()[i] != 0; }

Status check_size(const Cube& c) {
  if (c.empty()) return bad_input("fusion: empty cube");
  return ok_status();
}
}  // namespace

Status MeanFusion::fuse(const Cube& cube, Image& out) {
  if (auto s = check_size(cube); !s) return s;
  out.resize(cube.width(), cube.height());
  const std::size_t n = cube.plane_size();
  float* o = out.data();
  std::fill(o, o + n, 0.0F);
  for (int c = 0; c < cube.bands(); ++c) {
    const float* b = cube.band(c).data();
    for (std::size_t i = 0; i < n; ++i) o[i] += b[i];
  }
  const float inv = 1.0F / static_cast<float>(cube.bands());
  for (std::size_t i = 0; i < n; ++i) o[i] *= inv;
  return ok_status();
}

Status PcaFusion::fit_reference(const Cube& ref, const Mask* valid) {
  if (auto s = check_size(ref); !s) return s;
  const int C = ref.bands();
  const std::size_t n = ref.plane_size();
  Eigen::VectorXd mu = Eigen::VectorXd::Zero(C);
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(C, C);
  std::size_t count = 0;
  Eigen::VectorXd x(C);
  for (std::size_t i = 0; i < n; ++i) {
    if (!is_valid(valid, i)) continue;
    for (int c = 0; c < C; ++c) x(c) = static_cast<double>(ref.band(c)[i]);
    mu += x;
    cov.noalias() += x * x.transpose();
    ++count;
  }
  if (count < 2) return bad_input("pca: reference has fewer than 2 valid pixels");
  mu /= static_cast<double>(count);
  cov = cov / static_cast<double>(count) - mu * mu.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
  Eigen::VectorXd w = es.eigenvectors().col(C - 1);
  if (w.sum() < 0) w = -w;  // brighter scene -> brighter image
  const double l1 = w.cwiseAbs().sum();
  w_.resize(static_cast<std::size_t>(C));
  mu_.resize(static_cast<std::size_t>(C));
  for (int c = 0; c < C; ++c) {
    w_[static_cast<std::size_t>(c)] = static_cast<float>(w(c) / l1);
    mu_[static_cast<std::size_t>(c)] = static_cast<float>(mu(c));
  }
  offset_ = static_cast<float>(mu.mean());
  return ok_status();
}

Status PcaFusion::fuse(const Cube& cube, Image& out) {
  if (auto s = check_size(cube); !s) return s;
  if (w_.size() != static_cast<std::size_t>(cube.bands()))
    return bad_input("pca: fit_reference on a " + std::to_string(w_.size()) + "-band cube first");
  out.resize(cube.width(), cube.height());
  const std::size_t n = cube.plane_size();
  float* o = out.data();
  std::fill(o, o + n, offset_);
  for (int c = 0; c < cube.bands(); ++c) {
    const float* b = cube.band(c).data();
    const float w = w_[static_cast<std::size_t>(c)];
    const float m = mu_[static_cast<std::size_t>(c)];
    for (std::size_t i = 0; i < n; ++i) o[i] += w * (b[i] - m);
  }
  return ok_status();
}

Status PixelSelectionFusion::fit_reference(const Cube& ref, const Mask* valid) {
  if (auto s = check_size(ref); !s) return s;
  if (ref.bands() > 255) return bad_input("ps: more than 255 bands");
  const int C = ref.bands();
  const std::size_t n = ref.plane_size();
  mu_.assign(static_cast<std::size_t>(C), 0.0F);
  inv_sigma_.assign(static_cast<std::size_t>(C), 1.0F);
  double mu_sum = 0;
  double sd_sum = 0;
  for (int c = 0; c < C; ++c) {
    double s = 0;
    double s2 = 0;
    std::size_t k = 0;
    for (std::size_t i = 0; i < n; ++i) {
      if (!is_valid(valid, i)) continue;
      const double v = static_cast<double>(ref.band(c)[i]);
      s += v;
      s2 += v * v;
      ++k;
    }
    if (k < 2) return bad_input("ps: reference has fewer than 2 valid pixels");
    const double m = s / static_cast<double>(k);
    const double sd = std::sqrt(std::max(1e-12, s2 / static_cast<double>(k) - m * m));
    mu_[static_cast<std::size_t>(c)] = static_cast<float>(m);
    inv_sigma_[static_cast<std::size_t>(c)] = static_cast<float>(1.0 / sd);
    mu_sum += m;
    sd_sum += sd;
  }
  mu_bar_ = static_cast<float>(mu_sum / C);
  sigma_bar_ = static_cast<float>(sd_sum / C);
  // Size every buffer once: fuse() does not allocate for frames of the reference's size.
  map_.assign(n, 0);
  best_.assign(n, 0.0F);
  integral_.assign(static_cast<std::size_t>(ref.width() + 1) * static_cast<std::size_t>(ref.height() + 1), 0.0);
  z_.resize(ref.width(), ref.height());
  gx_.resize(ref.width(), ref.height());
  gy_.resize(ref.width(), ref.height());
  return ok_status();
}

Status PixelSelectionFusion::fuse(const Cube& cube, Image& out) {
  if (auto s = check_size(cube); !s) return s;
  if (mu_.size() != static_cast<std::size_t>(cube.bands()))
    return bad_input("ps: " + std::to_string(cube.bands()) + "-band cube, fitted on " + std::to_string(mu_.size()) +
                     " bands");
  const int W = cube.width();
  const int H = cube.height();
  const std::size_t n = cube.plane_size();
  if (map_.size() != n) {  // another frame size than the reference: resize (allocates once)
    map_.assign(n, 0);
    best_.assign(n, 0.0F);
    integral_.assign(static_cast<std::size_t>(W + 1) * static_cast<std::size_t>(H + 1), 0.0);
  }
  z_.resize(W, H);
  gx_.resize(W, H);
  gy_.resize(W, H);
  std::fill(best_.begin(), best_.end(), -1.0F);
  const auto W1 = static_cast<std::size_t>(W + 1);
  for (int c = 0; c < cube.bands(); ++c) {
    const float* b = cube.band(c).data();
    const float m = mu_[static_cast<std::size_t>(c)];
    const float is = inv_sigma_[static_cast<std::size_t>(c)];
    for (std::size_t i = 0; i < n; ++i) z_.data()[i] = (b[i] - m) * is;
    derivative_x(z_.view(), gx_.view());
    derivative_y(z_.view(), gy_.view());
    for (int y = 0; y < H; ++y) {
      double row = 0;
      const float* gxr = gx_.data() + static_cast<std::ptrdiff_t>(y) * W;
      const float* gyr = gy_.data() + static_cast<std::ptrdiff_t>(y) * W;
      double* irow = integral_.data() + static_cast<std::size_t>(y + 1) * W1;
      const double* iprev = integral_.data() + static_cast<std::size_t>(y) * W1;
      for (int x = 0; x < W; ++x) {
        row += static_cast<double>(std::sqrt(gxr[x] * gxr[x] + gyr[x] * gyr[x]));
        irow[x + 1] = iprev[x + 1] + row;
      }
    }
    for (int y = 0; y < H; ++y) {
      const auto y0 = static_cast<std::size_t>(std::max(0, y - radius_));
      const auto y1 = static_cast<std::size_t>(std::min(H, y + radius_ + 1));
      for (int x = 0; x < W; ++x) {
        const auto x0 = static_cast<std::size_t>(std::max(0, x - radius_));
        const auto x1 = static_cast<std::size_t>(std::min(W, x + radius_ + 1));
        const double sum =
            integral_[y1 * W1 + x1] - integral_[y0 * W1 + x1] - integral_[y1 * W1 + x0] + integral_[y0 * W1 + x0];
        const auto score = static_cast<float>(sum / static_cast<double>((x1 - x0) * (y1 - y0)));
        const std::size_t i = static_cast<std::size_t>(y * W + x);
        if (score > best_[i]) {
          best_[i] = score;
          map_[i] = static_cast<std::uint8_t>(c);
        }
      }
    }
  }
  out.resize(W, H);
  const float* d = cube.data();
  for (std::size_t i = 0; i < n; ++i) {
    const std::size_t c = map_[i];
    out.data()[i] = mu_bar_ + sigma_bar_ * (d[c * n + i] - mu_[c]) * inv_sigma_[c];
  }
  return ok_status();
}

Result<std::unique_ptr<Fusion>> make_fusion(std::string_view method) {
  if (method == "ps") return std::unique_ptr<Fusion>(new PixelSelectionFusion());
  if (method == "mean") return std::unique_ptr<Fusion>(new MeanFusion());
  if (method == "pca") return std::unique_ptr<Fusion>(new PcaFusion());
  return bad_input("fusion: unknown method '" + std::string(method) + "' (ps, mean, pca, lb)");
}

}  // namespace msvs
