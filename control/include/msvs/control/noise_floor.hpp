// The law's gain at the image noise floor. Pure: steps in, steps out; no I/O, no clock.
//
// Near the goal the photometric law's damped Gauss-Newton step z_k (control/dvs.hpp: delta) is the
// remaining pose error x_k seen through one frame's noise, z_k = x_k + n_k, with n_k fresh at every
// frame (the current image's noise) and of covariance R = H^-1 Sigma_g H^-1, where Sigma_g is the
// covariance of g = L^T e that one frame's noise gives (Dvs::gradient_noise measures it on two
// captures of the reference). Taking the whole step each iteration, as the law does, moves the
// camera by that noise at every frame: the pose wanders around the goal by about sqrt(R).
//
// This filter is the Kalman filter of x under the commanded motion (Kalman, 1960; the textbook
// form in Bar-Shalom, Li and Kirubarajan, "Estimation with Applications to Tracking and
// Navigation", 2001, ch. 5):
//   predict  x^- = x^+ - u (the displacement commanded), P^- = P^+ + Q, Q = q R + (m u)(m u)^T:
//            what the linear model misses per iteration, and the commanded displacement's own
//            error (the Gauss-Newton step of a non-linear cost is right to a fraction m of itself);
//   update   nu = z - x^-, S = P^- + R, K = P^- S^-1, x^+ = x^- + K nu, P^+ = (I - K) P^-.
// Far from the noise floor the displacements are large against R, so is Q, K stays near I and the
// law is the plain law. At the floor K falls like 1/n: the law averages the frames it has seen and the pose settles.
// Steps the model did not predict (a normalised innovation nu^T S^-1 nu above the chi-square
// quantile `reopen` for `persist` iterations in a row: a real change persists, a noise outlier does
// not) re-open the estimate: P^- += nu nu^T, the error is at least what was seen.
// With R = 0 (no noise measured: a clean camera) the filter returns every step unchanged.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <cmath>

namespace msvs {

template <int N>
class NoiseFloorFilter {
 public:
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;

  struct Config {
    double process = 1e-4;                                    // q: Q = q R + (m u)(m u)^T
    double motion = 0.5;                                      // m
    double reopen = N == 2 ? 13.82 : N == 3 ? 16.27 : 22.46;  // chi-square(N) at 0.999
    int persist = 3;
  };

  void configure(const Config& c) { cfg_ = c; }
  // The covariance of the step one frame's noise gives (symmetric, positive semi-definite).
  void set_noise(const Mat& R) {
    R_ = 0.5 * (R + R.transpose());
    active_ = R_.allFinite() && R_.trace() > 0;
    reset();
  }
  // The step's noise changed (a law whose normal equations change with the image: the reduced law of
  // a base), the estimate kept.
  void update_noise(const Mat& R) {
    R_ = 0.5 * (R + R.transpose());
    active_ = R_.allFinite() && R_.trace() > 0;
  }
  // The noise of this frame relative to the measured one (a photometric compensation that scales the
  // current image by a scales its noise by a: the law reports a^2, DvsStep::noise_scale).
  void set_noise_scale(double s) { scale_ = std::isfinite(s) && s > 0 ? s : 1.0; }
  [[nodiscard]] bool active() const { return active_; }
  [[nodiscard]] const Mat& noise() const { return R_; }
  // A new approach (a hand-over to the law): nothing known of the error yet.
  void reset() {
    x_.setZero();
    u_.setZero();
    P_.setZero();
    fresh_ = true;
    k_ = 1;
    nis_ = 0;
    remaining_ = 0;
    surprised_ = 0;
  }
  // The law's step measured this iteration -> the estimated remaining error (step units).
  Vec update(const Vec& z) {
    if (!active_ || !z.allFinite()) {
      k_ = 1;
      return z;
    }
    if (fresh_) {  // the first measurement: the estimate is the step itself
      fresh_ = false;
      x_ = z;
      P_ = scale_ * R_;
      k_ = 1;
      remaining_ = x_.dot(P_.ldlt().solve(x_)) / N;
      return x_;
    }
    const Mat R = scale_ * R_;
    const Vec mu = cfg_.motion * u_;
    Mat Pm = P_ + cfg_.process * R + mu * mu.transpose();
    const Vec nu = z - x_;
    Mat S = Pm + R;
    nis_ = nu.dot(S.ldlt().solve(nu));
    surprised_ = nis_ <= cfg_.reopen ? 0 : surprised_ + 1;
    if (surprised_ >= cfg_.persist || !std::isfinite(nis_)) {
      Pm += nu * nu.transpose();
      S = Pm + R;
      surprised_ = 0;
    }
    const Mat K = S.ldlt().solve(Pm.transpose()).transpose();  // Pm S^-1 (both symmetric)
    x_ += K * nu;
    P_ = (Mat::Identity() - K) * Pm;
    P_ = 0.5 * (P_ + P_.transpose());
    k_ = K.trace() / N;
    remaining_ = x_.dot(R.ldlt().solve(x_)) / N;
    return x_;
  }
  // The displacement commanded from the estimate (the law's gains and boost applied), step units.
  void applied(const Vec& u) {
    if (!active_ || fresh_ || !u.allFinite()) return;
    x_ -= u;
    u_ = u;
  }
  // The mean of K's diagonal at the last update (1: the plain law; 1/n: averaging n frames).
  [[nodiscard]] double gain() const { return k_; }
  // The estimated remaining error at the last update against one frame's noise, x^T R^-1 x / N
  // (below 1: the law's fixed point is within the noise of a single frame).
  [[nodiscard]] double remaining() const { return remaining_; }
  // The last normalised innovation squared.
  [[nodiscard]] double nis() const { return nis_; }

 private:
  Config cfg_{};
  Mat R_ = Mat::Zero();
  Mat P_ = Mat::Zero();
  Vec x_ = Vec::Zero(), u_ = Vec::Zero();
  bool active_ = false, fresh_ = true;
  double k_ = 1, nis_ = 0, remaining_ = 0, scale_ = 1;
  int surprised_ = 0;
};

}  // namespace msvs
