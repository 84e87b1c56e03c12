#include "msvs/control/base_servo.hpp"

#include <algorithm>
#include <cmath>

namespace msvs {

namespace {

double clamp_abs(double x, double m) { return std::clamp(x, -m, m); }

}  // namespace

Pose camera_on_base(double forward_m, double lateral_m, double height_m) {
  Pose p = Pose::Identity();
  Eigen::Matrix3d R;
  // Columns: the camera's x (right), y (down), z (optical axis) in the base frame.
  R.col(0) = Eigen::Vector3d(0, -1, 0);
  R.col(1) = Eigen::Vector3d(0, 0, -1);
  R.col(2) = Eigen::Vector3d(1, 0, 0);
  p.linear() = R;
  p.translation() = Eigen::Vector3d(forward_m, lateral_m, height_m);
  return p;
}

Mat63 base_to_camera_jacobian(const Pose& bMc) {
  const Eigen::Matrix3d cRb = bMc.linear().transpose();
  const Eigen::Vector3d btc = bMc.translation();
  Mat63 J = Mat63::Zero();
  // A base velocity v_b (linear) and w_b (angular), in the base frame, moves the camera with
  // v_c = cRb (v_b + w_b x btc), w_c = cRb w_b.
  J.block<3, 1>(0, 0) = cRb * Eigen::Vector3d(1, 0, 0);
  J.block<3, 1>(0, 1) = cRb * Eigen::Vector3d(0, 1, 0);
  const Eigen::Vector3d wz(0, 0, 1);
  J.block<3, 1>(0, 2) = cRb * wz.cross(btc);
  J.block<3, 1>(3, 2) = cRb * wz;
  return J;
}

bool limit_command(BaseCommand& c, const BaseCommand& last, const BaseLimits& lim, double dt) {
  const BaseCommand in = c;
  c.v = clamp_abs(c.v, lim.v_max);
  c.w = clamp_abs(c.w, lim.w_max);
  c.v = std::clamp(c.v, last.v - lim.a_max * dt, last.v + lim.a_max * dt);
  c.w = std::clamp(c.w, last.w - lim.alpha_max * dt, last.w + lim.alpha_max * dt);
  return c.v != in.v || c.w != in.w;
}

Status BaseServo::configure(const BaseServoConfig& cfg) {
  if (!(cfg.mu >= 0)) return bad_input("base servo: mu must be >= 0");
  if (!(cfg.gain_v > 0 && cfg.gain_w > 0)) return bad_input("base servo: gains must be > 0");
  if (!(cfg.boost_max >= 1)) return bad_input("base servo: boost_max must be >= 1");
  const BaseLimits& l = cfg.limits;
  if (!(l.v_max > 0 && l.w_max > 0 && l.a_max > 0 && l.alpha_max > 0))
    return bad_input("base servo: velocity and acceleration limits must be > 0");
  cfg_ = cfg;
  J_ = base_to_camera_jacobian(cfg.bMc);
  last_ = {};
  return ok_status();
}

Status BaseServo::step(const DvsStep& dvs, double dt, BaseServoStep& out) {
  out = {};
  if (!(dt > 0) || !std::isfinite(dt)) return bad_input("base servo: dt must be > 0");
  // Planar normal equations (vx, vy, wz) and the damped step; the goal estimate is -delta.
  const Eigen::Matrix3d H3 = J_.transpose() * dvs.H * J_;
  const Eigen::Vector3d g3 = J_.transpose() * dvs.g;
  Eigen::Matrix3d A3 = H3;
  A3.diagonal() += cfg_.mu * H3.diagonal();
  const Eigen::Vector3d d3 = A3.ldlt().solve(g3);
  out.goal = -d3;

  Eigen::Matrix2d H2;
  H2 << H3(0, 0), H3(0, 2), H3(2, 0), H3(2, 2);
  const Eigen::Vector2d g2(g3(0), g3(2));
  Eigen::Matrix2d A2 = H2;
  A2.diagonal() += cfg_.mu * H2.diagonal();
  Eigen::Vector2d d2 = A2.ldlt().solve(g2);
  if (sigma_g_.trace() > 0) {
    // The step's noise from the measured noise of g = L^T e projected on (vx, wz).
    Eigen::Matrix<double, 6, 2> J2;
    J2.col(0) = J_.col(0);
    J2.col(1) = J_.col(2);
    const Eigen::Matrix2d Sg = J2.transpose() * sigma_g_ * J2;
    const Eigen::Matrix2d Ai = A2.inverse();
    filter_.update_noise(Ai * Sg * Ai.transpose());
    d2 = filter_.update(d2);
  }
  double boost = 1;
  if (cfg_.adaptive) boost = std::min(cfg_.adaptive->boost(d2.cwiseAbs().maxCoeff()), cfg_.boost_max);
  BaseCommand c;
  c.v = -cfg_.gain_v * d2(0) * boost / dt;
  c.w = -cfg_.gain_w * d2(1) * boost / dt;
  // Braking bound: never faster than the base can stop within the remaining step
  // (|v| <= sqrt(2 a_max |delta|)), or a high gain overshoots against the acceleration limit.
  const double vb = std::sqrt(2 * cfg_.limits.a_max * std::abs(d2(0)));
  const double wb = std::sqrt(2 * cfg_.limits.alpha_max * std::abs(d2(1)));
  c.v = std::clamp(c.v, -vb, vb);
  c.w = std::clamp(c.w, -wb, wb);
  out.boost = boost;
  out.unlimited = c;
  if (!std::isfinite(c.v) || !std::isfinite(c.w) || !out.goal.allFinite()) {
    out.command = {};
    return runtime_error("base servo: non-finite command (v " + std::to_string(c.v) + ", w " + std::to_string(c.w) +
                         ")");
  }
  out.limited = limit_command(c, last_, cfg_.limits, dt);
  out.command = c;
  last_ = c;
  filter_.applied(Eigen::Vector2d(-c.v * dt, -c.w * dt));  // what the command takes off the estimate
  return ok_status();
}

}  // namespace msvs
