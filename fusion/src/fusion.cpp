#include "msvs/fusion/fusion.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>

#include "msvs/fusion/gradient.hpp"

namespace msvs {

namespace {
void band_moments(const Cube& c, std::vector<double>& mean, std::vector<double>& sd) {
  mean.assign(static_cast<std::size_t>(c.bands()), 0.0);
  sd.assign(static_cast<std::size_t>(c.bands()), 0.0);
  const double n = static_cast<double>(std::max<std::size_t>(1, c.plane_size()));
  for (int b = 0; b < c.bands(); ++b) {
    double s = 0, s2 = 0;
    for (const float v : c.band(b)) {
      s += static_cast<double>(v);
      s2 += static_cast<double>(v) * static_cast<double>(v);
    }
    const auto k = static_cast<std::size_t>(b);
    mean[k] = s / n;
    sd[k] = std::sqrt(std::max(0.0, s2 / n - mean[k] * mean[k]));
  }
}
}  // namespace

void ChromaticAdaptation::set_reference(const Cube& reference) { band_moments(reference, ref_mean_, ref_sd_); }

bool ChromaticAdaptation::apply(Cube& cube) {
  if (ref_mean_.empty() || static_cast<std::size_t>(cube.bands()) != ref_mean_.size()) return false;
  std::vector<double> m, sd;
  band_moments(cube, m, sd);
  for (std::size_t b = 0; b < m.size(); ++b)
    if (!(sd[b] > 1e-6) || !(ref_sd_[b] > 1e-6)) return false;
  gains_.resize(m.size());
  offsets_.resize(m.size());
  for (std::size_t b = 0; b < m.size(); ++b) {
    const double a = ref_sd_[b] / sd[b];
    gains_[b] = static_cast<float>(a);
    offsets_[b] = static_cast<float>(ref_mean_[b] - a * m[b]);
    for (float& v : cube.band(static_cast<int>(b))) v = gains_[b] * v + offsets_[b];
  }
  return true;
}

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

Status SnrMeanFusion::fit_reference(const Cube& ref, const Mask* valid) {
  if (auto s = check_size(ref); !s) return s;
  const int W = ref.width(), H = ref.height(), C = ref.bands();
  if (W < 3 || H < 3) return bad_input("fusion: snr needs at least 3x3 pixels");
  // A pixel's response counts when its whole 3x3 neighbourhood is valid.
  auto interior = [&](int y, int x) {
    if (valid == nullptr) return true;
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx)
        if ((*valid)(y + dy, x + dx) == 0) return false;
    return true;
  };
  // The floor keeps a clean band (quantisation only) from taking all the weight.
  constexpr float kMinSigma = 1e-3F;
  sigma_.assign(static_cast<std::size_t>(C), kMinSigma);
  for (int c = 0; c < C; ++c) {
    const float* b = ref.band(c).data();
    scratch_.clear();
    for (int y = 1; y < H - 1; ++y)
      for (int x = 1; x < W - 1; ++x) {
        if (!interior(y, x)) continue;
        const float* r0 = b + static_cast<std::ptrdiff_t>(y - 1) * W + x;
        const float* r1 = r0 + W;
        const float* r2 = r1 + W;
        const float v = (r0[-1] - 2 * r0[0] + r0[1]) - 2 * (r1[-1] - 2 * r1[0] + r1[1]) + (r2[-1] - 2 * r2[0] + r2[1]);
        scratch_.push_back(std::abs(v));
      }
    if (scratch_.empty()) return bad_input("fusion: snr: no valid 3x3 neighbourhood in the reference");
    auto mid = scratch_.begin() + static_cast<std::ptrdiff_t>(scratch_.size() / 2);
    std::nth_element(scratch_.begin(), mid, scratch_.end());
    sigma_[static_cast<std::size_t>(c)] = std::max(kMinSigma, 1.4826F * *mid / 6.0F);
  }
  w_.assign(static_cast<std::size_t>(C), 0.0F);
  double sum = 0;
  for (const float sg : sigma_) sum += 1.0 / (static_cast<double>(sg) * static_cast<double>(sg));
  for (std::size_t c = 0; c < sigma_.size(); ++c) {
    const auto sg = static_cast<double>(sigma_[c]);
    w_[c] = static_cast<float>(1.0 / (sg * sg) / sum);
  }
  return ok_status();
}

Status SnrMeanFusion::fuse(const Cube& cube, Image& out) {
  if (auto s = check_size(cube); !s) return s;
  const int C = cube.bands();
  if (w_.empty()) w_.assign(static_cast<std::size_t>(C), 1.0F / static_cast<float>(C));
  if (static_cast<int>(w_.size()) != C)
    return bad_input("fusion: snr fitted on " + std::to_string(w_.size()) + " bands, the cube has " +
                     std::to_string(C));
  out.resize(cube.width(), cube.height());
  const std::size_t n = cube.plane_size();
  float* o = out.data();
  std::fill(o, o + n, 0.0F);
  for (int c = 0; c < C; ++c) {
    const float* b = cube.band(c).data();
    const float w = w_[static_cast<std::size_t>(c)];
    for (std::size_t i = 0; i < n; ++i) o[i] += w * b[i];
  }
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
  if (method == "snr") return std::unique_ptr<Fusion>(new SnrMeanFusion());
  if (method == "pca") return std::unique_ptr<Fusion>(new PcaFusion());
  return bad_input("fusion: unknown method '" + std::string(method) + "' (ps, mean, snr, pca, lb)");
}

}  // namespace msvs
