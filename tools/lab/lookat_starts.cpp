#include "lookat_starts.hpp"

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "msvs/drivers/sim_camera.hpp"  // GaussianRng
#include "msvs/hal/pose.hpp"

namespace msvs::lab {

namespace {
constexpr const char* kFamilies4[] = {"vehicle", "forest", "rocks", "field"};
constexpr double kRanges[3] = {0.6, 0.6, 0.15};
constexpr double kCircleStep = 0.08;
constexpr int kCircles = 4;

// The camera at `from` looking at `at`: columns right, up, forward (the generator's, with its
// "up" reference (0, -1, 0): the desired camera looking along +z is the identity).
Eigen::Matrix3d look_at(const Eigen::Vector3d& from, const Eigen::Vector3d& at) {
  const Eigen::Vector3d fwd = (at - from).normalized();
  const Eigen::Vector3d right = fwd.cross(Eigen::Vector3d(0, -1, 0)).normalized();
  const Eigen::Vector3d up = fwd.cross(right).normalized();
  Eigen::Matrix3d R;
  R.col(0) = right;
  R.col(1) = up;
  R.col(2) = fwd;
  return R;
}
}  // namespace

std::vector<LookatStart> lookat_starts(double roll_max_deg, std::uint64_t seed, int count) {
  GaussianRng g(seed);
  const int per_circle = count / kCircles;
  std::vector<Eigen::Vector3d> pos(static_cast<std::size_t>(count));
  for (int a = 0; a < 3; ++a)  // as the generator: every start's x, then every y, then every z
    for (auto& p : pos) p(a) = kRanges[a] * (2 * g.uniform() - 1);
  std::vector<LookatStart> out;
  for (int c = 0; c < kCircles; ++c) {
    const double r = kCircleStep * (c + 1);
    for (int k = 0; k < per_circle; ++k) {
      const int i = c * per_circle + k;
      const double ang = std::numbers::pi * (2 * g.uniform() - 1);
      const double roll = per_circle > 1 ? -roll_max_deg + 2 * roll_max_deg * k / (per_circle - 1) : 0.0;
      // The world: the desired camera at the origin, the plane's centre at (0, 0, d).
      const Eigen::Vector3d P = pos[static_cast<std::size_t>(i)];
      const Eigen::Vector3d L(r * std::cos(ang), r * std::sin(ang), kLookatDistance);
      const Eigen::Matrix3d R =
          look_at(P, L) * Eigen::AngleAxisd(deg2rad(roll), Eigen::Vector3d::UnitZ()).toRotationMatrix().transpose();
      const Eigen::Vector3d tu = theta_u(R) * (180.0 / std::numbers::pi);
      LookatStart s;
      s.index = i;
      s.family = kFamilies4[i % 4];
      s.init = {P.x(), P.y(), P.z(), tu.x(), tu.y(), tu.z()};
      s.circle_m = r;
      s.roll_deg = roll;
      s.rotation_deg = tu.norm();
      s.translation_m = P.norm();
      out.push_back(s);
    }
  }
  return out;
}

std::string lookat_csv(const std::vector<LookatStart>& starts) {
  std::string out = "index,family,circle_m,roll_deg,tx_m,ty_m,tz_m,rx_deg,ry_deg,rz_deg\n";
  char b[256];
  for (const auto& s : starts) {
    std::snprintf(b, sizeof b, "%d,%s,%.2f,%.6f,%.9f,%.9f,%.9f,%.9f,%.9f,%.9f\n", s.index, s.family.c_str(), s.circle_m,
                  s.roll_deg, s.init[0], s.init[1], s.init[2], s.init[3], s.init[4], s.init[5]);
    out += b;
  }
  return out;
}

double lookat_plane_half_size(const std::vector<LookatStart>& starts) {
  const double h = kLookatSize / 2.0;
  double half = 0;
  for (const auto& s : starts) {
    const Pose cdMc =
        make_pose({s.init[0], s.init[1], s.init[2]}, {deg2rad(s.init[3]), deg2rad(s.init[4]), deg2rad(s.init[5])});
    for (const double u : {-h, h})
      for (const double v : {-h, h}) {
        const Eigen::Vector3d d = cdMc.linear() * Eigen::Vector3d(u / kLookatFocal, v / kLookatFocal, 1);
        if (d.z() <= 1e-9) return INFINITY;  // a corner ray parallel to the plane or away from it
        const double t = (kLookatDistance - cdMc.translation().z()) / d.z();
        const Eigen::Vector3d X = cdMc.translation() + t * d;
        half = std::max({half, std::abs(X.x()), std::abs(X.y())});
      }
  }
  return half;
}

}  // namespace msvs::lab
