// Rigid transforms and twists (value types). Conventions follow ViSP: aMb maps points from frame b
// to frame a; a camera twist is (v, omega) in the camera frame; theta-u is the axis-angle vector.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

namespace msvs {

using Vec6 = Eigen::Matrix<double, 6, 1>;
using Mat6 = Eigen::Matrix<double, 6, 6>;
using Pose = Eigen::Isometry3d;

inline double deg2rad(double d) { return d * std::numbers::pi / 180.0; }
inline double rad2deg(double r) { return r * 180.0 / std::numbers::pi; }

inline Eigen::Matrix3d rotation_from_theta_u(const Eigen::Vector3d& tu) {
  const double th = tu.norm();
  if (th < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(th, tu / th).toRotationMatrix();
}

inline Eigen::Vector3d theta_u(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

// Pose from translation (m) and theta-u (rad).
inline Pose make_pose(const Eigen::Vector3d& t, const Eigen::Vector3d& tu) {
  Pose p = Pose::Identity();
  p.linear() = rotation_from_theta_u(tu);
  p.translation() = t;
  return p;
}

inline Eigen::Matrix3d skew(const Eigen::Vector3d& w) {
  Eigen::Matrix3d s;
  s << 0, -w.z(), w.y(), w.z(), 0, -w.x(), -w.y(), w.x(), 0;
  return s;
}

// SE(3) exponential of the twist xi = (v, w) (already multiplied by the sample time): the motion of
// a frame moving with constant velocity for that time, expressed in its starting frame.
inline Pose se3_exp(const Vec6& xi) {
  const Eigen::Vector3d v = xi.head<3>();
  const Eigen::Vector3d w = xi.tail<3>();
  const double th = w.norm();
  const Eigen::Matrix3d W = skew(w);
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Matrix3d V = Eigen::Matrix3d::Identity();
  if (th < 1e-9) {
    R += W;
    V += 0.5 * W;
  } else {
    const double a = std::sin(th) / th;
    const double b = (1 - std::cos(th)) / (th * th);
    const double c = (th - std::sin(th)) / (th * th * th);
    R += a * W + b * W * W;
    V += b * W + c * W * W;
  }
  Pose p = Pose::Identity();
  p.linear() = R;
  p.translation() = V * v;
  return p;
}

// Translation error (m) and rotation error (deg) of a relative pose.
inline double translation_error(const Pose& rel) { return rel.translation().norm(); }
inline double rotation_error_deg(const Pose& rel) { return rad2deg(Eigen::AngleAxisd(rel.linear()).angle()); }

}  // namespace msvs
