#include "msvs/control/dock_estimate.hpp"

#include <cmath>

namespace msvs {

PlanarPose advance(PlanarPose p, const OdomPose& a, const OdomPose& b) {
  const double c0 = std::cos(a.yaw), s0 = std::sin(a.yaw);
  const double ddx = b.x - a.x, ddy = b.y - a.y;
  const double lx = c0 * ddx + s0 * ddy, ly = -s0 * ddx + c0 * ddy;
  const double ce = std::cos(p.yaw), se = std::sin(p.yaw);
  p.x += ce * lx - se * ly;
  p.y += se * lx + ce * ly;
  p.yaw += b.yaw - a.yaw;
  return p;
}

PlanarPose advance_by_twist(PlanarPose p, double v_mps, double w_radps, double dt) {
  const double ym = p.yaw + 0.5 * w_radps * dt;
  p.x += v_mps * std::cos(ym) * dt;
  p.y += v_mps * std::sin(ym) * dt;
  p.yaw += w_radps * dt;
  return p;
}

PlanarPose blend(const PlanarPose& p, const PlanarPose& m, double k) {
  return {p.x + k * (m.x - p.x), p.y + k * (m.y - p.y), p.yaw + k * (m.yaw - p.yaw)};
}

Pose camera_pose(const PlanarPose& p, const Pose& bMc) {
  Pose bdMb = Pose::Identity();
  bdMb.linear() = Eigen::AngleAxisd(p.yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  bdMb.translation() = Eigen::Vector3d(p.x, p.y, 0);
  return (bMc.inverse() * bdMb * bMc).inverse();
}

PlanarPose planar_pose(const Pose& cMcd, const Pose& bMc) {
  const Pose bdMb = bMc * cMcd.inverse() * bMc.inverse();  // b*Mb = bMc c*Mc cMb
  return {bdMb.translation().x(), bdMb.translation().y(), std::atan2(bdMb.linear()(1, 0), bdMb.linear()(0, 0))};
}

}  // namespace msvs
