#include "msvs/control/dvs.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <cmath>

namespace msvs {

namespace {

// Dot product with 8 independent partial sums: vectorises without -ffast-math.
float dot(const float* a, const float* b, int n) {
  float acc[8] = {};
  int i = 0;
  for (; i + 8 <= n; i += 8)
    for (int k = 0; k < 8; ++k) acc[k] += a[i + k] * b[i + k];
  float tail = 0;
  for (; i < n; ++i) tail += a[i] * b[i];
  return ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7])) + tail;
}

// H (upper triangle, 21 entries) and g from one image row of interaction rows and errors.
void accumulate(const float* const L[6], const float* e, int n, double H[21], double g[6]) {
  int k = 0;
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) H[k++] += static_cast<double>(dot(L[a], L[b], n));
  for (int a = 0; a < 6; ++a) g[a] += static_cast<double>(dot(L[a], e, n));
}

Mat6 unpack(const double H[21]) {
  Mat6 M;
  int k = 0;
  for (int a = 0; a < 6; ++a)
    for (int b = a; b < 6; ++b) {
      M(a, b) = H[k];
      M(b, a) = H[k];
      ++k;
    }
  return M;
}

}  // namespace

Status Dvs::configure(const DvsConfig& cfg) {
  if (cfg.cam.width <= 2 * cfg.border || cfg.cam.height <= 2 * cfg.border)
    return bad_input("dvs: image " + std::to_string(cfg.cam.width) + "x" + std::to_string(cfg.cam.height) +
                     " too small for border " + std::to_string(cfg.border));
  if (cfg.border < 3) return bad_input("dvs: border must be at least 3 (the derivative filter's radius)");
  if (!(cfg.plane.distance > 0)) return bad_input("dvs: plane distance must be > 0");
  if (!(cfg.cam.px > 0 && cfg.cam.py > 0)) return bad_input("dvs: focal lengths must be > 0");
  cfg_ = cfg;
  W_ = cfg.cam.width;
  H_ = cfg.cam.height;
  x_.resize(static_cast<std::size_t>(W_));
  y_.resize(static_cast<std::size_t>(H_));
  for (int u = 0; u < W_; ++u) x_[static_cast<std::size_t>(u)] = static_cast<float>((u - cfg.cam.u0) / cfg.cam.px);
  for (int v = 0; v < H_; ++v) y_[static_cast<std::size_t>(v)] = static_cast<float>((v - cfg.cam.v0) / cfg.cam.py);
  const auto n = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  ref_.assign(n, 0.0F);
  rvalid_.assign(n, 0);
  ref_gu_.assign(n, 0.0F);
  ref_gv_.assign(n, 0.0F);
  scratch_.assign(7 * static_cast<std::size_t>(W_), 0.0F);
  Lstar_.clear();
  if (cfg.interaction == InteractionAt::kDesired) Lstar_.assign(6 * n, 0.0F);
  has_ref_ = false;
  return ok_status();
}

void Dvs::row_interaction(int y, const float* gu, const float* gv, float* const L[6]) const {
  const Eigen::Vector3d& nrm = cfg_.plane.normal;
  const auto yy = y_[static_cast<std::size_t>(y)];
  const auto a = static_cast<float>(nrm.x() / cfg_.plane.distance);
  const float bz = static_cast<float>((nrm.y() * static_cast<double>(yy) + nrm.z()) / cfg_.plane.distance);
  const auto px = static_cast<float>(cfg_.cam.px);
  const auto py = static_cast<float>(cfg_.cam.py);
  for (int u = 0; u < W_; ++u) {
    const float x = x_[static_cast<std::size_t>(u)];
    const float iz = a * x + bz;
    const float Ix = px * gu[u];
    const float Iy = py * gv[u];
    L[0][u] = Ix * iz;
    L[1][u] = Iy * iz;
    L[2][u] = -(x * Ix + yy * Iy) * iz;
    L[3][u] = -x * yy * Ix - (1 + yy * yy) * Iy;
    L[4][u] = (1 + x * x) * Ix + x * yy * Iy;
    L[5][u] = x * Iy - yy * Ix;
  }
}

Vec6 Dvs::interaction_row(int u, int v, float gu, float gv) const {
  const float x = x_[static_cast<std::size_t>(u)];
  const float yy = y_[static_cast<std::size_t>(v)];
  const double iz = (cfg_.plane.normal.x() * static_cast<double>(x) + cfg_.plane.normal.y() * static_cast<double>(yy) +
                     cfg_.plane.normal.z()) / cfg_.plane.distance;
  const double Ix = cfg_.cam.px * static_cast<double>(gu);
  const double Iy = cfg_.cam.py * static_cast<double>(gv);
  const double xd = x;
  const double yd = yy;
  Vec6 row;
  row << Ix * iz, Iy * iz, -(xd * Ix + yd * Iy) * iz, -xd * yd * Ix - (1 + yd * yd) * Iy, (1 + xd * xd) * Ix + xd * yd * Iy,
      xd * Iy - yd * Ix;
  return row;
}

Status Dvs::set_reference(ConstImageView desired, ConstImageView gu, ConstImageView gv, const Mask* valid) {
  if (desired.width != W_ || desired.height != H_ || gu.width != W_ || gv.width != W_ || gu.height != H_ ||
      gv.height != H_)
    return bad_input("dvs: reference size does not match the configured camera");
  for (int y = 0; y < H_; ++y)
    for (int x = 0; x < W_; ++x) {
      const auto i = static_cast<std::size_t>(y * W_ + x);
      const bool inside = x >= cfg_.border && x < W_ - cfg_.border && y >= cfg_.border && y < H_ - cfg_.border;
      ref_[i] = desired(y, x);
      ref_gu_[i] = gu(y, x);
      ref_gv_[i] = gv(y, x);
      rvalid_[i] = static_cast<std::uint8_t>(inside && (valid == nullptr || (*valid)(y, x) != 0));
    }
  if (cfg_.interaction == InteractionAt::kDesired) {
    std::fill(std::begin(Hstar_), std::end(Hstar_), 0.0);
    double g[6] = {};
    const std::size_t n = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
    for (int y = 0; y < H_; ++y) {
      float* L[6];
      for (int k = 0; k < 6; ++k)
        L[k] = Lstar_.data() + static_cast<std::size_t>(k) * n + static_cast<std::size_t>(y * W_);
      row_interaction(y, ref_gu_.data() + y * W_, ref_gv_.data() + y * W_, L);
      for (int u = 0; u < W_; ++u)
        if (rvalid_[static_cast<std::size_t>(y * W_ + u)] == 0)
          for (auto& l : L) l[u] = 0.0F;
      float* e = scratch_.data();
      std::fill(e, e + W_, 0.0F);
      accumulate(L, e, W_, Hstar_, g);
    }
  }
  has_ref_ = true;
  return ok_status();
}

double photometric_sse_255(ConstImageView current, ConstImageView desired, const Mask* current_valid,
                           const Mask* desired_valid, int border) {
  double s = 0;
  for (int y = border; y < current.height - border; ++y)
    for (int x = border; x < current.width - border; ++x) {
      if ((current_valid != nullptr && (*current_valid)(y, x) == 0) ||
          (desired_valid != nullptr && (*desired_valid)(y, x) == 0))
        continue;
      const double e = 255.0 * static_cast<double>(current(y, x) - desired(y, x));
      s += e * e;
    }
  return s;
}

Status Dvs::step(ConstImageView current, ConstImageView gu, ConstImageView gv, const Mask* valid, int iteration,
                 double dt, DvsStep& out) {
  if (!has_ref_) return bad_input("dvs: no reference image");
  if (current.width != W_ || current.height != H_) return bad_input("dvs: image size does not match the reference");
  if (!(dt > 0)) return bad_input("dvs: dt must be > 0");
  const bool need_grad = cfg_.interaction != InteractionAt::kDesired;
  if (need_grad && (gu.width != W_ || gu.height != H_ || gv.width != W_ || gv.height != H_))
    return bad_input("dvs: current gradients missing or of the wrong size");

  double Hacc[21] = {};
  double g[6] = {};
  double sse = 0;
  std::size_t used = 0;
  const std::size_t n = static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_);
  float* e = scratch_.data() + 6 * static_cast<std::size_t>(W_);
  float* Lrow[6];
  for (int k = 0; k < 6; ++k) Lrow[k] = scratch_.data() + static_cast<std::size_t>(k * W_);
  for (int y = cfg_.border; y < H_ - cfg_.border; ++y) {
    const auto row0 = static_cast<std::size_t>(y * W_);
    const float* cur = current.row(y);
    const std::uint8_t* cv = valid != nullptr ? valid->data() + row0 : nullptr;
    bool any_lost = false;
    for (int u = 0; u < W_; ++u) {
      const bool ok = rvalid_[row0 + static_cast<std::size_t>(u)] != 0 && (cv == nullptr || cv[u] != 0);
      const float d = ok ? cur[u] - ref_[row0 + static_cast<std::size_t>(u)] : 0.0F;
      e[u] = d;
      sse += static_cast<double>(d) * static_cast<double>(d);
      used += ok ? 1U : 0U;
      any_lost = any_lost || (!ok && rvalid_[row0 + static_cast<std::size_t>(u)] != 0);
    }
    if (cfg_.interaction == InteractionAt::kDesired) {
      const float* L[6];
      for (int k = 0; k < 6; ++k) L[k] = Lstar_.data() + static_cast<std::size_t>(k) * n + row0;
      for (int a = 0; a < 6; ++a) g[a] += static_cast<double>(dot(L[a], e, W_));
      if (any_lost) {
        // Pixels valid in the reference but not in this frame leave H*.
        for (int u = 0; u < W_; ++u) {
          if (rvalid_[row0 + static_cast<std::size_t>(u)] == 0 || cv == nullptr || cv[u] != 0) continue;
          int k = 0;
          for (int a = 0; a < 6; ++a)
            for (int b = a; b < 6; ++b) Hacc[k++] -= static_cast<double>(L[a][u]) * static_cast<double>(L[b][u]);
        }
      }
    } else {
      const float* cgu = gu.row(y);
      const float* cgv = gv.row(y);
      // The gradients used for L go into scratch rows L3, L4; row_interaction then reads each
      // pixel's gradient before it writes that pixel's row, so it can work in place.
      float* mgu = Lrow[3];
      float* mgv = Lrow[4];
      if (cfg_.interaction == InteractionAt::kMean) {
        for (int u = 0; u < W_; ++u) {
          mgu[u] = 0.5F * (cgu[u] + ref_gu_[row0 + static_cast<std::size_t>(u)]);
          mgv[u] = 0.5F * (cgv[u] + ref_gv_[row0 + static_cast<std::size_t>(u)]);
        }
      } else {
        std::copy(cgu, cgu + W_, mgu);
        std::copy(cgv, cgv + W_, mgv);
      }
      row_interaction(y, mgu, mgv, Lrow);
      for (int u = 0; u < W_; ++u)
        if (rvalid_[row0 + static_cast<std::size_t>(u)] == 0 || (cv != nullptr && cv[u] == 0))
          for (auto* l : Lrow) l[u] = 0.0F;
      const float* const* Lc = Lrow;
      accumulate(Lc, e, W_, Hacc, g);
    }
  }
  Mat6 H = unpack(Hacc);
  if (cfg_.interaction == InteractionAt::kDesired) H += unpack(Hstar_);
  const double mu = iteration < cfg_.mu_switch_iteration ? cfg_.mu_initial : cfg_.mu_final;
  Mat6 A = H;
  A.diagonal() += mu * H.diagonal();
  Vec6 gv6;
  for (int a = 0; a < 6; ++a) gv6(a) = g[a];
  const Vec6 delta = A.ldlt().solve(gv6);
  out.delta = delta;
  out.mu = mu;
  out.pixels = used;
  out.sse_255 = sse * 255.0 * 255.0;
  out.rmse = used > 0 ? std::sqrt(sse / static_cast<double>(used)) : 0.0;
  out.gain_boost = cfg_.adaptive ? cfg_.adaptive->boost(delta.cwiseAbs().maxCoeff()) : 1.0;
  if (used < 6 || !delta.allFinite()) {
    out.velocity.setZero();
    return runtime_error("dvs: degenerate step (" + std::to_string(used) + " usable pixels)");
  }
  out.velocity = -(cfg_.gain.cwiseProduct(delta)) * (out.gain_boost / dt);
  return ok_status();
}

}  // namespace msvs
