#include "msvs/control/photometric.hpp"

#include <algorithm>
#include <cmath>

namespace msvs {

void PhotometricCompensator::configure(Photometric mode, int window, int width, int height) {
  mode_ = mode;
  window_ = std::max(1, window);
  W_ = width;
  H_ = height;
}

void PhotometricCompensator::set_reference(ConstImageView ref, const std::uint8_t* valid) {
  const auto np = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  ref_.resize(np);
  rvalid_.resize(np);
  for (int y = 0; y < H_; ++y)
    for (int x = 0; x < W_; ++x) {
      const auto i = static_cast<std::size_t>(y * W_ + x);
      ref_[i] = ref(y, x);
      rvalid_[i] = valid == nullptr ? 1 : valid[i];
    }
  if (mode_ == Photometric::kLocal) window_moments(ref, rvalid_.data(), ref_mean_, ref_sd_);
}

void PhotometricCompensator::window_moments(ConstImageView img, const std::uint8_t* valid, std::vector<float>& mean,
                                            std::vector<float>& sd) {
  // Summed-area tables of the valid pixels' count, sum and sum of squares, (W + 1) x (H + 1) each.
  const auto W1 = static_cast<std::size_t>(W_ + 1);
  const std::size_t plane = W1 * static_cast<std::size_t>(H_ + 1);
  sat_.assign(3 * plane, 0.0);
  double* cnt = sat_.data();
  double* sum = cnt + plane;
  double* sq = sum + plane;
  for (int y = 0; y < H_; ++y) {
    double rc = 0, rs = 0, rq = 0;
    const float* row = img.row(y);
    for (int x = 0; x < W_; ++x) {
      const bool ok = valid[static_cast<std::size_t>(y * W_ + x)] != 0;
      const double v = ok ? static_cast<double>(row[x]) : 0.0;
      rc += ok ? 1.0 : 0.0;
      rs += v;
      rq += v * v;
      const std::size_t i = static_cast<std::size_t>(y + 1) * W1 + static_cast<std::size_t>(x + 1);
      cnt[i] = cnt[i - W1] + rc;
      sum[i] = sum[i - W1] + rs;
      sq[i] = sq[i - W1] + rq;
    }
  }
  const auto np = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  mean.assign(np, 0.0F);
  sd.assign(np, 0.0F);
  const int r = window_;
  for (int y = 0; y < H_; ++y) {
    const auto y0 = static_cast<std::size_t>(std::max(0, y - r)),
               y1 = static_cast<std::size_t>(std::min(H_, y + r + 1));
    for (int x = 0; x < W_; ++x) {
      const auto x0 = static_cast<std::size_t>(std::max(0, x - r)),
                 x1 = static_cast<std::size_t>(std::min(W_, x + r + 1));
      auto box = [&](const double* t) { return t[y1 * W1 + x1] - t[y0 * W1 + x1] - t[y1 * W1 + x0] + t[y0 * W1 + x0]; };
      const double n = box(cnt);
      if (n < 1) continue;
      const double m = box(sum) / n;
      const auto i = static_cast<std::size_t>(y * W_ + x);
      mean[i] = static_cast<float>(m);
      sd[i] = static_cast<float>(std::sqrt(std::max(0.0, box(sq) / n - m * m)));
    }
  }
}

bool PhotometricCompensator::apply(ConstImageView cur, const std::uint8_t* valid, int border, std::vector<float>& out,
                                   double& a, double& b) {
  a = 1;
  b = 0;
  const auto np = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  out.resize(np);
  both_.resize(np);
  for (int y = 0; y < H_; ++y)
    for (int x = 0; x < W_; ++x) {
      const auto i = static_cast<std::size_t>(y * W_ + x);
      const bool inside = x >= border && x < W_ - border && y >= border && y < H_ - border;
      both_[i] = static_cast<std::uint8_t>(inside && rvalid_[i] != 0 && (valid == nullptr || valid[i] != 0));
    }
  if (mode_ == Photometric::kLocal) {
    window_moments(cur, both_.data(), cur_mean_, cur_sd_);
    // The reference's moments over the same pixels when this frame lost some.
    bool lost = false;
    for (std::size_t i = 0; i < np && !lost; ++i) lost = rvalid_[i] != 0 && both_[i] == 0 && valid != nullptr;
    if (lost) window_moments(ConstImageView{ref_.data(), W_, H_, W_}, both_.data(), ref_mean_, ref_sd_);
    constexpr float kEps2 = 1e-4F;  // (0.01)^2: a window flatter than 1 % of full scale is not amplified
    gains_.resize(np);
    for (int y = 0; y < H_; ++y) {
      const float* c = cur.row(y);
      for (int x = 0; x < W_; ++x) {
        const auto i = static_cast<std::size_t>(y * W_ + x);
        const float g = std::sqrt((ref_sd_[i] * ref_sd_[i] + kEps2) / (cur_sd_[i] * cur_sd_[i] + kEps2));
        gains_[i] = g;
        out[i] = g * (c[x] - cur_mean_[i]) + ref_mean_[i];
      }
    }
    if (lost) window_moments(ConstImageView{ref_.data(), W_, H_, W_}, rvalid_.data(), ref_mean_, ref_sd_);
    return true;
  }
  double sc = 0, scc = 0, sr = 0, srr = 0;
  std::size_t n = 0;
  for (int y = 0; y < H_; ++y) {
    const float* c = cur.row(y);
    for (int x = 0; x < W_; ++x) {
      const auto i = static_cast<std::size_t>(y * W_ + x);
      if (both_[i] == 0) continue;
      const double cv = static_cast<double>(c[x]), rv = static_cast<double>(ref_[i]);
      sc += cv;
      scc += cv * cv;
      sr += rv;
      srr += rv * rv;
      ++n;
    }
  }
  if (n < 2) return false;
  const double inv = 1.0 / static_cast<double>(n);
  const double mc = sc * inv, mr = sr * inv;
  const double vc = std::max(0.0, scc * inv - mc * mc), vr = std::max(0.0, srr * inv - mr * mr);
  if (!(vc > 1e-12) || !(vr > 1e-12)) return false;
  a = std::sqrt(vr / vc);
  b = mr - a * mc;
  const auto fa = static_cast<float>(a), fb = static_cast<float>(b);
  for (int y = 0; y < H_; ++y) {
    const float* c = cur.row(y);
    for (int x = 0; x < W_; ++x) out[static_cast<std::size_t>(y * W_ + x)] = fa * c[x] + fb;
  }
  return true;
}

}  // namespace msvs
