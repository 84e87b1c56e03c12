// ViSP 3.5's headers do not compile as C++20, so everything that touches ViSP lives in this C++17
// file behind a plain interface (visp_shim.hpp).
#include "visp_shim.hpp"

#include <visp3/core/vpExponentialMap.h>
#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpImage.h>
#include <visp3/core/vpMath.h>
#include <visp3/robot/vpImageSimulator.h>
#include <visp3/robot/vpSimulatorCamera.h>
#include <visp3/visual_features/vpFeatureLuminance.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <vector>

namespace msvs::bench {
namespace {
double median_ms(int reps, const std::function<void()>& fn) {
  std::vector<double> t;
  fn();
  for (int i = 0; i < reps; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    fn();
    t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::nth_element(t.begin(), t.begin() + static_cast<long>(t.size() / 2), t.end());
  return t[t.size() / 2];
}
vpImage<unsigned char> wrap(const unsigned char* p, int W, int H) {
  vpImage<unsigned char> I(static_cast<unsigned>(H), static_cast<unsigned>(W));
  std::copy(p, p + static_cast<std::size_t>(W) * static_cast<std::size_t>(H), I.bitmap);
  return I;
}
}  // namespace

// ViSP's LM example loop body: sI.buildFrom(I), error, v = -lambda (mu D + H*)^-1 L*^T e.
double visp_time_feature_law(const unsigned char* desired, const unsigned char* current, int W, int H, double px,
                             double py, double u0, double v0, int reps) {
  vpImage<unsigned char> Id = wrap(desired, W, H);
  vpImage<unsigned char> I = wrap(current, W, H);
  vpCameraParameters cam(px, py, u0, v0);
  vpFeatureLuminance sI;
  vpFeatureLuminance sId;
  sI.init(Id.getHeight(), Id.getWidth(), 1.0);
  sI.setCameraParameters(cam);
  sId.init(Id.getHeight(), Id.getWidth(), 1.0);
  sId.setCameraParameters(cam);
  sId.buildFrom(Id);
  sI.buildFrom(Id);
  vpMatrix Lsd;
  sId.interaction(Lsd);
  const vpMatrix Hsd = Lsd.AtA();
  vpMatrix diagHsd(6, 6);
  diagHsd.eye();
  for (unsigned i = 0; i < 6; ++i) diagHsd[i][i] = Hsd[i][i];
  const vpMatrix LsdT = Lsd.t();
  vpColVector error;
  vpColVector vel;
  return median_ms(reps, [&] {
    sI.buildFrom(I);
    sI.error(sId, error);
    const vpMatrix Hm = ((0.01 * diagHsd) + Hsd).inverseByLU();
    vel = -30.0 * Hm * LsdT * error;
  });
}

// ViSP's photometricVisualServoingWithoutVpServo example, rebuilt on the library: Klimt on a
// 0.6 x 0.43 m quad, 320x240, lambda 30, mu 0.01 -> 1e-4 after 90 iterations, dt 0.04, SSE < 1e4.
VispServoResult visp_run_servo(const unsigned char* texture, int tw, int th, const CdMc* start, int max_iters) {
  vpImage<unsigned char> Itex = wrap(texture, tw, th);
  vpColVector X[4];
  for (auto& p : X) p.resize(3);
  X[0][0] = -0.3;
  X[0][1] = -0.215;
  X[0][2] = 0;
  X[1][0] = 0.3;
  X[1][1] = -0.215;
  X[1][2] = 0;
  X[2][0] = 0.3;
  X[2][1] = 0.215;
  X[2][2] = 0;
  X[3][0] = -0.3;
  X[3][1] = 0.215;
  X[3][2] = 0;
  vpImageSimulator sim;
  sim.setInterpolationType(vpImageSimulator::BILINEAR_INTERPOLATION);
  sim.init(Itex, X);
  vpCameraParameters cam(870, 870, 160, 120);
  vpHomogeneousMatrix cdMo(0, 0, 1, 0, 0, 0);
  sim.setCameraPosition(cdMo);
  vpImage<unsigned char> Id(240, 320, 0);
  sim.getImage(Id, cam);
  vpHomogeneousMatrix cMo(0, 0, 1.2, vpMath::rad(15), vpMath::rad(-5), vpMath::rad(20));
  if (start != nullptr) {  // msvs' convention (cdMc) to ViSP's absolute pose of the plane
    const vpHomogeneousMatrix cdMc(
        vpTranslationVector(start->tx, start->ty, start->tz),
        vpThetaUVector(vpMath::rad(start->rx), vpMath::rad(start->ry), vpMath::rad(start->rz)));
    cMo = cdMc.inverse() * cdMo;
  }
  vpHomogeneousMatrix wMo;
  vpSimulatorCamera robot;
  robot.setSamplingTime(0.04);
  vpHomogeneousMatrix wMc = wMo * cMo.inverse();
  robot.setPosition(wMc);
  vpImage<unsigned char> I(240, 320, 0);
  sim.setCameraPosition(cMo);
  sim.getImage(I, cam);
  vpFeatureLuminance sI;
  vpFeatureLuminance sId;
  sI.init(240, 320, 1.0);
  sI.setCameraParameters(cam);
  sI.buildFrom(I);
  sId.init(240, 320, 1.0);
  sId.setCameraParameters(cam);
  sId.buildFrom(Id);
  vpMatrix Lsd;
  sId.interaction(Lsd);
  const vpMatrix Hsd = Lsd.AtA();
  vpMatrix diagHsd(6, 6);
  diagHsd.eye();
  for (unsigned i = 0; i < 6; ++i) diagHsd[i][i] = Hsd[i][i];
  double mu = 0.01;
  const double lambda = 30;
  vpColVector error;
  double sse = 1e10;
  int iter = 1;
  for (; iter < max_iters && sse > 1e4; ++iter) {
    robot.getPosition(wMc);
    cMo = wMc.inverse() * wMo;
    sim.setCameraPosition(cMo);
    sim.getImage(I, cam);
    sI.buildFrom(I);
    sI.error(sId, error);
    sse = error.sumSquare();
    if (iter > 90) mu = 0.0001;
    const vpMatrix H = ((mu * diagHsd) + Hsd).inverseByLU();
    const vpColVector v = -lambda * H * Lsd.t() * error;
    robot.setVelocity(vpRobot::CAMERA_FRAME, v);
  }
  // The pose the last image was rendered from (the loop's last command is not applied by then).
  const vpHomogeneousMatrix cdMc = cdMo * cMo.inverse();
  const vpTranslationVector t = cdMc.getTranslationVector();
  const vpThetaUVector tu(cdMc.getRotationMatrix());
  VispServoResult r;
  r.iterations = iter - 1;
  r.t_mm = t.frobeniusNorm() * 1000;
  r.r_deg = vpMath::deg(std::sqrt(tu.sumSquare()));
  r.sse = sse;
  r.stopped = sse <= 1e4;
  for (unsigned i = 0; i < 3; ++i) {
    r.t[i] = t[i];
    r.tu_deg[i] = vpMath::deg(tu[i]);
  }
  return r;
}

namespace {
vpHomogeneousMatrix from_array(const double m[16]) {
  vpHomogeneousMatrix M;
  for (unsigned r = 0; r < 4; ++r)
    for (unsigned c = 0; c < 4; ++c) M[r][c] = m[4 * r + c];
  return M;
}
void to_array(const vpHomogeneousMatrix& M, double m[16]) {
  for (unsigned r = 0; r < 4; ++r)
    for (unsigned c = 0; c < 4; ++c) m[4 * r + c] = M[r][c];
}
}  // namespace

VispServoResult visp_servo_rendered(const VispRenderedServo& cfg, const double cdMo_a[16], const double cMo0[16],
                                    const std::function<void(const double cMo[16], unsigned char* out)>& render) {
  const auto W = static_cast<unsigned>(cfg.width), H = static_cast<unsigned>(cfg.height);
  vpCameraParameters cam(cfg.px, cfg.py, cfg.u0, cfg.v0);
  const vpHomogeneousMatrix cdMo = from_array(cdMo_a);
  vpHomogeneousMatrix cMo = from_array(cMo0);
  vpImage<unsigned char> Id(H, W, 0), I(H, W, 0);
  double m[16];
  to_array(cdMo, m);
  render(m, Id.bitmap);
  vpFeatureLuminance sI, sId;
  sI.init(H, W, 1.0);
  sI.setCameraParameters(cam);
  sId.init(H, W, 1.0);
  sId.setCameraParameters(cam);
  sId.buildFrom(Id);
  vpMatrix Lsd;
  sId.interaction(Lsd);
  const vpMatrix Hsd = Lsd.AtA();
  vpMatrix diagHsd(6, 6);
  diagHsd.eye();
  for (unsigned i = 0; i < 6; ++i) diagHsd[i][i] = Hsd[i][i];
  const vpMatrix LsdT = Lsd.t();
  double mu = 0.01, sse = 1e30;
  const double lambda = 30, dt = 0.04;
  vpColVector error;
  int iter = 0;
  for (; iter < cfg.max_iters; ++iter) {
    to_array(cMo, m);
    render(m, I.bitmap);
    sI.buildFrom(I);
    sI.error(sId, error);
    sse = error.sumSquare();
    if (sse <= cfg.sse_stop) break;
    if (iter > 90) mu = 0.0001;
    const vpColVector v = -lambda * ((mu * diagHsd) + Hsd).inverseByLU() * LsdT * error;
    cMo = vpExponentialMap::direct(v, dt).inverse() * cMo;  // the camera moves, the plane does not
  }
  const vpHomogeneousMatrix cdMc = cdMo * cMo.inverse();
  const vpTranslationVector t = cdMc.getTranslationVector();
  const vpThetaUVector tu(cdMc.getRotationMatrix());
  VispServoResult r;
  r.iterations = iter;
  r.t_mm = t.frobeniusNorm() * 1000;
  r.r_deg = vpMath::deg(std::sqrt(tu.sumSquare()));
  r.sse = sse;
  r.stopped = sse <= cfg.sse_stop;
  for (unsigned i = 0; i < 3; ++i) {
    r.t[i] = t[i];
    r.tu_deg[i] = vpMath::deg(tu[i]);
  }
  return r;
}

}  // namespace msvs::bench
