#include "msvs/control/planar_tracker.hpp"

#include <cmath>
#include <limits>

namespace msvs {

namespace {

// Bilinear sample; the caller guarantees 0 <= u < W - 1 and 0 <= v < H - 1.
inline float bilinear(ConstImageView im, double u, double v) {
  const int x0 = static_cast<int>(u), y0 = static_cast<int>(v);
  const auto fx = static_cast<float>(u - x0), fy = static_cast<float>(v - y0);
  const float* r0 = im.row(y0) + x0;
  const float* r1 = im.row(y0 + 1) + x0;
  return (1 - fy) * ((1 - fx) * r0[0] + fx * r0[1]) + fy * ((1 - fx) * r1[0] + fx * r1[1]);
}

}  // namespace

Status PlanarTracker::configure(const PlanarTrackerConfig& cfg) {
  if (cfg.cam.width < 8 || cfg.cam.height < 8) return bad_input("tracker: image too small");
  if (!(cfg.plane.distance > 0)) return bad_input("tracker: plane distance must be > 0");
  if (cfg.max_iterations < 1) return bad_input("tracker: max_iterations must be >= 1");
  cfg_ = cfg;
  return ok_status();
}

Status PlanarTracker::set_reference(ConstImageView ref) {
  if (ref.width != cfg_.cam.width || ref.height != cfg_.cam.height)
    return bad_input("tracker: reference size does not match the intrinsics");
  W_ = ref.width;
  H_ = ref.height;
  ref_.resize(static_cast<std::size_t>(W_) * static_cast<std::size_t>(H_));
  xw_.resize(3 * ref_.size());
  const Eigen::Vector3d n = cfg_.plane.normal;
  for (int v = 0; v < H_; ++v)
    for (int u = 0; u < W_; ++u) {
      const auto i = static_cast<std::size_t>(v * W_ + u);
      ref_[i] = ref(v, u);
      const Eigen::Vector3d ray((u - cfg_.cam.u0) / cfg_.cam.px, (v - cfg_.cam.v0) / cfg_.cam.py, 1.0);
      const double den = n.dot(ray);
      if (den <= 1e-9) {
        xw_[3 * i] = std::numeric_limits<float>::quiet_NaN();
        continue;
      }
      const Eigen::Vector3d X = cfg_.bMc * (ray * (cfg_.plane.distance / den));
      for (int k = 0; k < 3; ++k) xw_[3 * i + static_cast<std::size_t>(k)] = static_cast<float>(X(k));
    }
  return ok_status();
}

Status PlanarTracker::track(ConstImageView cur, ConstImageView gu, ConstImageView gv, const PlanarPose& init,
                            TrackResult& out, TrackLight light, const Mask* cur_valid) const {
  if (ref_.empty()) return bad_input("tracker: no reference");
  if (cur.width != W_ || cur.height != H_ || gu.width != W_ || gv.width != W_)
    return bad_input("tracker: image size does not match the reference");
  const Eigen::Matrix3d cRb = cfg_.bMc.linear().transpose();
  const Eigen::Vector3d ctb = -(cRb * cfg_.bMc.translation());
  const double px = cfg_.cam.px, py = cfg_.cam.py, u0 = cfg_.cam.u0, v0 = cfg_.cam.v0;
  const int b = cfg_.border;
  std::size_t candidates = 0;
  for (int v = b; v < H_ - b; ++v)
    for (int u = b; u < W_ - b; ++u) candidates += std::isnan(xw_[3 * static_cast<std::size_t>(v * W_ + u)]) ? 0u : 1u;

  PlanarPose p = init;
  out = {};
  out.light = light;
  if (light.order < 0 || light.order > 2) return bad_input("tracker: light order must be 0, 1 or 2");
  if (cur_valid != nullptr && (cur_valid->width() != W_ || cur_valid->height() != H_))
    return bad_input("tracker: the current image's mask does not match the reference");
  // Unknowns: x, y, yaw, then the light's (3x3, 5x5 or 6x6).
  const int n = light.order == 0 ? 3 : light.order == 1 ? 5 : 6;
  for (int it = 0; it < cfg_.max_iterations; ++it) {
    const double c = std::cos(p.yaw), s = std::sin(p.yaw);
    Eigen::Matrix3d RzT;
    RzT << c, s, 0, -s, c, 0, 0, 0, 1;
    const Eigen::Matrix3d M = cRb * RzT;  // world direction -> camera
    const Eigen::Vector3d dx = -(M * Eigen::Vector3d::UnitX());
    const Eigen::Vector3d dy = -(M * Eigen::Vector3d::UnitY());
    Eigen::Matrix<double, 6, 6> Hm = Eigen::Matrix<double, 6, 6>::Zero();
    Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
    const double lg = light.gain, lo = light.bias, lq = light.quad;
    double sse = 0;
    std::size_t used = 0, landed = 0;  // landed: in the image (the pose's test); used: and not masked
    for (int v = b; v < H_ - b; ++v) {
      for (int u = b; u < W_ - b; ++u) {
        const auto i = static_cast<std::size_t>(v * W_ + u);
        const float* xw = &xw_[3 * i];
        if (std::isnan(xw[0])) continue;
        const Eigen::Vector3d Xw(static_cast<double>(xw[0]), static_cast<double>(xw[1]), static_cast<double>(xw[2]));
        const Eigen::Vector3d Xb = RzT * (Xw - Eigen::Vector3d(p.x, p.y, 0));
        const Eigen::Vector3d Xc = cRb * Xb + ctb;
        if (Xc.z() <= 1e-6) continue;
        const double iz = 1.0 / Xc.z();
        const double uc = px * Xc.x() * iz + u0, vc = py * Xc.y() * iz + v0;
        if (!(uc >= 0 && vc >= 0 && uc < W_ - 1 && vc < H_ - 1)) continue;
        ++landed;
        if (cur_valid != nullptr && (*cur_valid)(static_cast<int>(vc + 0.5), static_cast<int>(uc + 0.5)) == 0) continue;
        const double r = static_cast<double>(ref_[i]);
        const double e = static_cast<double>(bilinear(cur, uc, vc)) - (lg * r + lo + lq * (r - 0.5) * (r - 0.5));
        const double Iu = static_cast<double>(bilinear(gu, uc, vc)), Iv = static_cast<double>(bilinear(gv, uc, vc));
        // d(Xc)/d(yaw) = cRb * (-(e_z x Xb)).
        const Eigen::Vector3d dth = cRb * (-Eigen::Vector3d::UnitZ().cross(Xb));
        double J[6] = {0, 0, 0, -r, -1.0, -(r - 0.5) * (r - 0.5)};
        const Eigen::Vector3d* d[3] = {&dx, &dy, &dth};
        for (int k = 0; k < 3; ++k) {
          const Eigen::Vector3d& q = *d[k];
          const double du = px * (q.x() * Xc.z() - Xc.x() * q.z()) * iz * iz;
          const double dv = py * (q.y() * Xc.z() - Xc.y() * q.z()) * iz * iz;
          J[k] = Iu * du + Iv * dv;
        }
        for (int a = 0; a < n; ++a) {
          g(a) += J[a] * e;
          for (int c2 = a; c2 < n; ++c2) Hm(a, c2) += J[a] * J[c2];
        }
        sse += e * e;
        ++used;
      }
    }
    for (int a = 0; a < n; ++a)
      for (int c2 = 0; c2 < a; ++c2) Hm(a, c2) = Hm(c2, a);
    out.pixels = used;
    out.rmse = used > 0 ? std::sqrt(sse / static_cast<double>(used)) : 0.0;
    out.iterations = it + 1;
    if (static_cast<double>(landed) < cfg_.min_valid_fraction * static_cast<double>(candidates))
      return runtime_error("tracker: only " + std::to_string(landed) + " reference pixels land in the image");
    if (used < 100) return runtime_error("tracker: only " + std::to_string(used) + " usable pixels (saturated)");
    // The n x n system (at most 6 x 6: sized on the stack, no allocation); the unknowns beyond n stay 0.
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, 0, 6, 6> A = Hm.topLeftCorner(n, n);
    A.diagonal() += cfg_.mu * A.diagonal().eval();
    Eigen::Matrix<double, 6, 1> step = Eigen::Matrix<double, 6, 1>::Zero();
    step.head(n) = -A.ldlt().solve(g.head(n));
    if (!step.allFinite()) return runtime_error("tracker: singular alignment");
    p.x += step(0);
    p.y += step(1);
    p.yaw += step(2);
    light.gain += step(3);
    light.bias += step(4);
    light.quad += step(5);
    // A tone curve that is not increasing over [0, 1] is not a light change.
    if (!(light.gain - std::abs(light.quad) > 0.05)) return runtime_error("tracker: the estimated gain collapsed");
    out.pose = p;
    out.light = light;
    // The gain and bias are on the image's scale, the pose on metres and radians: one tolerance.
    if (step.head<3>().cwiseAbs().maxCoeff() < cfg_.step_tolerance) {
      out.converged = true;
      break;
    }
  }
  return ok_status();
}

}  // namespace msvs
