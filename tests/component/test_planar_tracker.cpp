// Planar pose tracking against the wall world's ground truth, and the docking manoeuvre on a
// kinematic base with the tracked pose in the loop.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "fusion_factory.hpp"
#include "msvs/control/base_servo.hpp"
#include "msvs/control/docking.hpp"
#include "msvs/control/planar_tracker.hpp"
#include "msvs/drivers/wall_world.hpp"
#include "msvs/fusion/fusion.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {
namespace {

struct Scene {
  WallWorldConfig wc;
  std::unique_ptr<WallWorld> world;
  std::unique_ptr<Fusion> fusion;
  int ref_frames = 1;
  PlanarTracker tracker;
  Cube cube;
  Mask mask;
  Image fused, smooth, tmp, gu, gv;
  explicit Scene(int n, double noise_var = 0, double noise_mean = 0, const std::string& method = "mean",
                 int reference_frames = 1, std::uint64_t seed = 1) {
    wc.seed = seed;
    fusion = std::move(compose_fusion(method, "", "auto").value());
    const double f = 0.5 * n / std::tan(20.0 * M_PI / 180);
    wc.cam = {f, f, (n - 1) / 2.0, (n - 1) / 2.0, n, n};
    wc.bMc = camera_on_base(0.2, 0, 0.3);
    wc.wall_width_m = 4;
    wc.wall_height_m = 2.5;
    wc.noise = {noise_mean, noise_var, 3};
    world = std::move(WallWorld::create(wc).value());
    PlanarTrackerConfig tc;
    tc.cam = wc.cam;
    tc.plane = {Eigen::Vector3d(0, 0, 1), 1.0};
    tc.bMc = wc.bMc;
    EXPECT_TRUE(tracker.configure(tc).ok());
    // The reference: the mean of reference_frames captures at the desired pose.
    Cube acc;
    for (int k = 0; k < reference_frames; ++k) {
      world->render({0, 0, 0}, cube, mask);
      if (k == 0)
        acc = cube;
      else
        for (std::size_t i = 0; i < cube.size(); ++i) acc.data()[i] += cube.data()[i];
    }
    for (std::size_t i = 0; i < acc.size(); ++i) acc.data()[i] /= static_cast<float>(reference_frames);
    EXPECT_TRUE(fusion->fuse(acc, fused).ok());
    gaussian_blur(fused.view(), 1.0F, smooth, tmp);
    EXPECT_TRUE(tracker.set_reference(smooth.view()).ok());
  }
  void image(const BasePose2& p) {
    world->render(p, cube, mask);
    ASSERT_TRUE(fusion->fuse(cube, fused).ok());
    gaussian_blur(fused.view(), 1.0F, smooth, tmp);
    gradients(smooth.view(), gu, gv);
  }
  TrackResult track(const BasePose2& truth, const PlanarPose& init) {
    image(truth);
    TrackResult r;
    EXPECT_TRUE(tracker.track(smooth.view(), gu.view(), gv.view(), init, r).ok());
    return r;
  }
};

TEST(PlanarTracker, ResolvesTheLateralOffsetThatTheReducedLawLeaves) {
  Scene s(96);
  // Where the reduced law stops from the HIL start: 13 cm to the side, yaw compensating.
  const BasePose2 valley{0.019, 0.134, -5.64 * M_PI / 180};
  const TrackResult r = s.track(valley, {});
  std::printf("valley: tracked %.4f %.4f %.3f deg in %d iterations, rmse %.4f\n", r.pose.x, r.pose.y,
              r.pose.yaw * 180 / M_PI, r.iterations, r.rmse);
  EXPECT_NEAR(r.pose.x, valley.x, 0.003);
  EXPECT_NEAR(r.pose.y, valley.y, 0.003);
  EXPECT_NEAR(r.pose.yaw, valley.yaw, 0.003);
}

// The weak lateral/yaw mode, measured: on clean renders of four vehicle textures (learned fusion,
// 128 px), started from the truth, the alignment settles a few millimetres off along that mode once
// the base is turned (docs/robot-service.md quotes the printed maximum). Bounded so that a worse
// tracker fails here.
TEST(PlanarTracker, TheWeakModeBiasWhileTurnedIsMillimetres) {
  double worst_y = 0, worst_yaw = 0;
  for (int seed = 1; seed <= 4; ++seed) {
    Scene s(128, 0, 0, "lb", 1, static_cast<std::uint64_t>(seed));
    for (double x : {-0.15, -0.08, 0.0})
      for (double yaw_deg : {-6.0, 0.0, 6.0}) {
        const BasePose2 t{x, 0.0, yaw_deg * M_PI / 180};
        const TrackResult r = s.track(t, {t.x, t.y + 0.03, t.yaw});
        worst_y = std::max(worst_y, std::abs(r.pose.y - t.y));
        worst_yaw = std::max(worst_yaw, std::abs(r.pose.yaw - t.yaw) * 180 / M_PI);
        if (x == 0.0 && yaw_deg == 0.0) {  // at the goal itself: exact
          EXPECT_NEAR(r.pose.y, 0, 1e-3) << seed;
          EXPECT_NEAR(r.pose.yaw, 0, 0.02 * M_PI / 180) << seed;
        }
      }
  }
  std::printf("weak-mode bias, turned up to 6 degrees: worst lateral %.1f mm, worst yaw %.2f deg\n", 1000 * worst_y,
              worst_yaw);
  EXPECT_LT(worst_y, 0.015);
  EXPECT_LT(worst_yaw, 0.6);
}

TEST(PlanarTracker, FollowsABackOffWarmStarted) {
  Scene s(96);
  PlanarPose est{0.019, 0.134, -5.64 * M_PI / 180};
  for (int k = 1; k <= 20; ++k) {  // 2 cm per frame back and to the goal axis
    const BasePose2 truth{0.019 - 0.02 * k, 0.134 - 0.006 * k, (-5.64 + 0.3 * k) * M_PI / 180};
    const TrackResult r = s.track(truth, est);
    est = r.pose;
    ASSERT_NEAR(est.x, truth.x, 0.006) << k;
    ASSERT_NEAR(est.y, truth.y, 0.006) << k;
    ASSERT_NEAR(est.yaw, truth.yaw, 0.006) << k;
  }
}

// The light changed since the reference: the current image is a tone curve of what brightness
// constancy expects (here 0.8 I + 0.05 + 0.2 (I - 1/2)^2, increasing). Order 0 is pulled off the
// pose; the gain and bias (order 1) and the tone curve (order 2) are estimated with it. A quarter
// of the view, saturated, is left out by the current image's mask.
TEST(PlanarTracker, EstimatesTheLightWithThePose) {
  Scene s(96);
  const BasePose2 truth{-0.02, 0.015, 0.5 * M_PI / 180};
  s.image(truth);
  for (std::size_t i = 0; i < s.smooth.size(); ++i) {
    const float v = s.smooth.data()[i];
    s.smooth.data()[i] = 0.8F * v + 0.05F + 0.2F * (v - 0.5F) * (v - 0.5F);
  }
  Mask usable(96, 96, 1);
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 48; ++x)
      if (y < 48) {
        s.smooth(y, x) = 1.0F;  // clipped: no structure, no light
        usable(y, x) = 0;
      }
  gradients(s.smooth.view(), s.gu, s.gv);
  std::vector<std::uint8_t> scratch;
  erode_mask(usable, filter_support(1.0F), scratch);  // (as the loop does: the derivative's support)
  auto err = [&](const TrackResult& r) { return std::hypot(r.pose.x - truth.x, r.pose.y - truth.y); };
  TrackResult r0, r1, r2;
  ASSERT_TRUE(s.tracker.track(s.smooth.view(), s.gu.view(), s.gv.view(), {}, r0, {}, &usable).ok());
  ASSERT_TRUE(s.tracker.track(s.smooth.view(), s.gu.view(), s.gv.view(), {}, r1, {1}, &usable).ok());
  ASSERT_TRUE(
      s.tracker
          .track(s.smooth.view(), s.gu.view(), s.gv.view(), r1.pose, r2, {2, r1.light.gain, r1.light.bias}, &usable)
          .ok());
  std::printf("light: order 0 %.1f mm, order 1 %.1f mm (gain %.3f bias %.3f), order 2 %.1f mm (%.3f %.3f %.3f)\n",
              1000 * err(r0), 1000 * err(r1), r1.light.gain, r1.light.bias, 1000 * err(r2), r2.light.gain,
              r2.light.bias, r2.light.quad);
  EXPECT_GT(err(r0), 0.01) << "brightness constancy under another light";
  EXPECT_LT(err(r2), 0.003);  // (the tracker's tolerance under its own light, ResolvesTheLateralOffset...)
  EXPECT_LT(err(r2), err(r1));
  EXPECT_NEAR(r2.light.gain, 0.8, 0.02);
  EXPECT_NEAR(r2.light.bias, 0.05, 0.01);
  EXPECT_NEAR(r2.light.quad, 0.2, 0.03);
  EXPECT_EQ(r2.light.order, 2);
  // Without the mask the clipped quarter pulls the light and the pose.
  TrackResult unmasked;
  const Status st = s.tracker.track(s.smooth.view(), s.gu.view(), s.gv.view(), r1.pose, unmasked, r2.light);
  EXPECT_TRUE(!st || err(unmasked) > 2 * err(r2) || std::abs(unmasked.light.gain - 0.8) > 0.02);
  // A light order the tracker does not know, or a mask of another size, is refused by name.
  TrackLight bad;
  bad.order = 3;
  EXPECT_EQ(s.tracker.track(s.smooth.view(), s.gu.view(), s.gv.view(), {}, r0, bad).error().message,
            "tracker: light order must be 0, 1 or 2");
  Mask small(10, 10, 1);
  EXPECT_FALSE(s.tracker.track(s.smooth.view(), s.gu.view(), s.gv.view(), {}, r0, {1}, &small).ok());
}

TEST(PlanarTracker, WithThePapersNoiseAveragedOverFrames) {
  // 96 px, learned fusion, a reference averaged over 30 captures (as the loop takes it). One noisy
  // frame is off along the weak lateral/yaw mode by centimetres; the mean over 20 frames (what the
  // loop's filter does at the goal) is not.
  Scene s(96, 0.02, 0.05, "lb", 30);
  const BasePose2 truth{-0.1, 0.05, 2 * M_PI / 180};
  PlanarPose mean;
  double worst_y = 0;
  const int n = 20;
  for (int k = 0; k < n; ++k) {
    const TrackResult r = s.track(truth, {});
    mean.x += r.pose.x / n;
    mean.y += r.pose.y / n;
    mean.yaw += r.pose.yaw / n;
    worst_y = std::max(worst_y, std::abs(r.pose.y - truth.y));
  }
  std::printf(
      "noisy 96 px: mean of %d frames %.4f %.4f %.3f deg (truth %.3f %.3f %.2f); worst single-frame y error %.1f mm\n",
      n, mean.x, mean.y, mean.yaw * 180 / M_PI, truth.x, truth.y, truth.yaw * 180 / M_PI, 1000 * worst_y);
  EXPECT_NEAR(mean.x, truth.x, 0.005);
  EXPECT_NEAR(mean.y, truth.y, 0.01);
  EXPECT_NEAR(mean.yaw, truth.yaw, 0.5 * M_PI / 180);
}

TEST(Docking, TakesOutALateralOffsetOnAUnicycle) {
  DockingLaw d;
  ASSERT_TRUE(d.configure({}).ok());
  PlanarPose p{0.019, 0.134, -5.64 * M_PI / 180};
  d.reset(p);
  EXPECT_EQ(d.phase(), DockPhase::kBackOff);
  const double dt = 0.1;
  double min_x = 0, max_abs_yaw = 0;
  int k = 0;
  int final_steps = 0;
  for (; k < 2000 && final_steps < 30; ++k) {
    const BaseCommand c = d.step(p, dt);
    const double ym = p.yaw + 0.5 * c.w * dt;
    p.x += c.v * std::cos(ym) * dt;
    p.y += c.v * std::sin(ym) * dt;
    p.yaw += c.w * dt;
    min_x = std::min(min_x, p.x);
    max_abs_yaw = std::max(max_abs_yaw, std::abs(p.yaw));
    final_steps = d.phase() == DockPhase::kFinal ? final_steps + 1 : 0;
  }
  std::printf("docking: %d steps, back to %.2f m, max yaw %.1f deg, end %.4f %.4f %.3f deg\n", k, min_x,
              max_abs_yaw * 180 / M_PI, p.x, p.y, p.yaw * 180 / M_PI);
  EXPECT_EQ(d.phase(), DockPhase::kFinal);
  EXPECT_LT(std::hypot(p.x, p.y), 0.005);
  EXPECT_LT(std::abs(p.yaw), 0.005);
  EXPECT_LT(max_abs_yaw, 40 * M_PI / 180) << "the camera must keep facing the wall";
}

// An approach that ends past the goal (the estimate jittered, the base coasted) backs up to it:
// the final phase holds the forward offset at zero as well as the heading (in the VM HIL an
// overshoot of 8 mm stayed forever when the final phase only turned).
TEST(Docking, AnOvershootIsTakenBackNotKept) {
  DockingLaw d;
  DockingConfig cfg;
  cfg.final_x_m = 0.0025;
  ASSERT_TRUE(d.configure(cfg).ok());
  PlanarPose p{0.0083, 0.001, 0.0};
  d.reset(p);
  EXPECT_EQ(d.phase(), DockPhase::kApproach) << "no lateral offset: no back-off";
  const double dt = 0.8;  // the VM's 1.25 Hz
  for (int k = 0; k < 60; ++k) {
    const BaseCommand c = d.step(p, dt);
    p.x += c.v * std::cos(p.yaw) * dt;
    p.y += c.v * std::sin(p.yaw) * dt;
    p.yaw += c.w * dt;
  }
  EXPECT_EQ(d.phase(), DockPhase::kFinal);
  EXPECT_LT(std::abs(p.x), 0.001) << p.x;
  EXPECT_LT(std::abs(p.y), 0.002) << p.y;
}

}  // namespace
}  // namespace msvs
