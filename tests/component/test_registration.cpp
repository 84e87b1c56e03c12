// Registration for large displacements (control/registration): the pose <-> homography round trip
// over a known plane, ESM alignment from a nearby start, global Fourier-Mellin registration from
// starts a photometric law cannot reach (rotations about the optical axis up to 180 degrees, 0.4 m
// of range), and the refusal of a view of another scene.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>

#include "msvs/control/registration.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/fusion.hpp"

namespace msvs {
namespace {

TEST(Registration, PoseHomographyRoundTrip) {
  const Intrinsics cam{700, 700, 256, 256, 512, 512};
  for (const Eigen::Vector3d& nrm : {Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(0.2, -0.1, 1).normalized()}) {
    const PlaneDepth plane{nrm, 0.8};
    for (int k = 0; k < 20; ++k) {
      const double s = k / 20.0;
      const Pose cMcd = make_pose({0.1 * s - 0.05, 0.2 * s - 0.1, 0.4 * s - 0.3},
                                  {deg2rad(10 * s - 5), deg2rad(-8 * s), deg2rad(360 * s - 180)});
      const Eigen::Matrix3d H = homography_from_pose(cMcd, cam, plane) * (k % 2 ? -2.5 : 0.7);  // any scale
      auto p = pose_from_homography(H, cam, plane);
      ASSERT_TRUE(p.ok());
      EXPECT_LT(translation_error(p.value().inverse() * cMcd), 1e-9) << k;
      EXPECT_LT(rotation_error_deg(p.value().inverse() * cMcd), 1e-7) << k;
    }
  }
}

// The default scenario's geometry at 256 px: a 0.8 m plane of scene texture 0.8 m ahead.
struct Scene {
  Intrinsics cam{350, 350, 127.5, 127.5, 256, 256};
  PlanarTarget target;
  Pose cdMo = make_pose({0, 0, 0.8}, {0, 0, 0});
  PlaneDepth plane{{0, 0, 1}, 0.8};
  MeanFusion fuse;
  explicit Scene(const std::string& family, double plane_m = 0.8) {
    target = {generate_scene({family, 1, 512}).value(), plane_m, plane_m};
  }
  // The fused view from cdMc (the camera's pose in the desired camera's frame).
  void view(const Pose& cdMc, Image& img, Mask& valid) {
    SimCamera c(cam, &target);
    c.set_pose(cdMc.inverse() * cdMo);
    Cube cube;
    c.render(cube, valid);
    ASSERT_TRUE(fuse.fuse(cube, img).ok());
  }
};

TEST(Registration, EsmAlignsANearbyView) {
  Scene s("vehicle");
  Image ref, cur;
  Mask rv, cv;
  s.view(Pose::Identity(), ref, rv);
  const Pose cdMc = make_pose({0.03, -0.02, -0.05}, {deg2rad(2), deg2rad(-3), deg2rad(8)});
  s.view(cdMc, cur, cv);
  HomographyAligner al;
  ASSERT_TRUE(al.configure({}).ok());
  ASSERT_TRUE(al.set_reference(ref.view(), &rv).ok());
  ASSERT_TRUE(al.set_current(cur.view(), &cv).ok());
  AlignResult r;
  ASSERT_TRUE(al.align(Eigen::Matrix3d::Identity(), al.levels() - 1, r).ok());
  ASSERT_TRUE(r.ok);
  EXPECT_GT(r.zncc, 0.98);
  auto p = pose_from_homography(r.H, s.cam, s.plane);
  ASSERT_TRUE(p.ok());
  const Pose err = p.value() * cdMc;  // estimated cMcd times the true cdMc: identity when exact
  std::printf("ESM from %.0f mm / %.1f deg: %d iterations, zncc %.4f, error %.2f mm %.3f deg\n",
              1000 * translation_error(cdMc), rotation_error_deg(cdMc), r.iterations, r.zncc,
              1000 * translation_error(err), rotation_error_deg(err));
  EXPECT_LT(translation_error(err), 0.003);
  EXPECT_LT(rotation_error_deg(err), 0.3);
}

// A far-off start (a homography that sends most pixels to 1e12, one near the horizon line that
// sends some to infinity, one with NaN): the aligner refuses it, reading no pixel outside the image.
// (Before the bounds were checked in double, the conversion of 1e12 to int read far before the
// image and crashed a benchmark run.)
TEST(Registration, AWildHomographyIsRefusedNotReadOutOfBounds) {
  Scene s("vehicle");
  Image ref, cur;
  Mask rv, cv;
  s.view(Pose::Identity(), ref, rv);
  s.view(make_pose({0.01, 0, 0}, {0, 0, 0}), cur, cv);
  HomographyAligner al;
  ASSERT_TRUE(al.configure({}).ok());
  ASSERT_TRUE(al.set_reference(ref.view(), &rv).ok());
  ASSERT_TRUE(al.set_current(cur.view(), &cv).ok());
  Eigen::Matrix3d huge = Eigen::Matrix3d::Identity() * 1e12;
  huge(2, 2) = 1;
  Eigen::Matrix3d horizon = Eigen::Matrix3d::Identity();
  horizon(2, 0) = 1.0;  // hz = x + 1: 0 on the line x = -1 (normalised), tiny near it
  horizon(2, 2) = 1e-12;
  Eigen::Matrix3d nan = Eigen::Matrix3d::Identity();
  nan(0, 2) = std::numeric_limits<double>::quiet_NaN();
  for (const Eigen::Matrix3d& H : {huge, horizon, nan}) {
    AlignResult r;
    const Status st = al.align(H, al.levels() - 1, r);
    EXPECT_FALSE(st.ok() && r.ok && r.zncc > 0.9);
  }
}

struct Start {
  double tx, ty, tz, rx, ry, rz;
};

void expect_registered(const std::string& family, const Start& a, double plane_m = 0.8) {
  Scene s(family, plane_m);
  Image ref, cur;
  Mask rv, cv;
  s.view(Pose::Identity(), ref, rv);
  const Pose cdMc = make_pose({a.tx, a.ty, a.tz}, {deg2rad(a.rx), deg2rad(a.ry), deg2rad(a.rz)});
  s.view(cdMc, cur, cv);
  GlobalRegistrar reg;
  ASSERT_TRUE(reg.configure({}, {}).ok());
  ASSERT_TRUE(reg.set_reference(ref.view(), &rv).ok());
  reg.set_plane(s.cam, s.plane);
  RegistrationResult r;
  ASSERT_TRUE(reg.register_image(cur.view(), &cv, r).ok());
  auto p = pose_from_homography(r.best.H, s.cam, s.plane);
  ASSERT_TRUE(p.ok());
  const Pose err = p.value() * cdMc;
  std::printf(
      "%s from (%.2f %.2f %.2f m, %.0f %.0f %.0f deg): %s%s, %d hypotheses, FM %.1f deg x%.3f, zncc %.3f, "
      "error %.1f mm %.2f deg\n",
      family.c_str(), a.tx, a.ty, a.tz, a.rx, a.ry, a.rz, r.accepted ? "accepted" : "refused",
      r.searched ? " (searched)" : "", r.hypotheses, r.rotation_deg, r.scale, r.best.zncc,
      1000 * translation_error(err), rotation_error_deg(err));
  for (const auto& t : r.tried)
    std::printf("   tried %7.1f deg x%.3f -> zncc %.3f%s %s\n", t.rotation_deg, t.scale, t.zncc,
                t.refined ? " (refined)" : "", t.failure);
  EXPECT_TRUE(r.accepted);
  EXPECT_LT(translation_error(err), 0.02);
  EXPECT_LT(rotation_error_deg(err), 1.0);
}

TEST(Registration, GlobalFromLargeRotationsAndRange) {
  for (double rz : {15.0, 45.0, 90.0, 150.0, -150.0, 180.0}) expect_registered("vehicle", {0, 0, -0.4, 0, 0, rz}, 2.0);
  expect_registered("vehicle", {0, 0, 0.3, 0, 0, 120}, 2.0);
  expect_registered("forest", {0, 0, -0.4, 0, 0, 150}, 2.0);
  expect_registered("vehicle", {0.1, -0.05, -0.3, 8, -6, 70}, 2.0);
}

TEST(Registration, AnotherSceneIsRefused) {
  Scene a("vehicle", 2.0), b("rocks", 2.0);
  Image ref, cur;
  Mask rv, cv;
  a.view(Pose::Identity(), ref, rv);
  b.view(make_pose({0, 0, -0.2}, {0, 0, deg2rad(40)}), cur, cv);
  GlobalRegistrar reg;
  ASSERT_TRUE(reg.configure({}, {}).ok());
  ASSERT_TRUE(reg.set_reference(ref.view(), &rv).ok());
  reg.set_plane(a.cam, a.plane);
  RegistrationResult r;
  ASSERT_TRUE(reg.register_image(cur.view(), &cv, r).ok());
  std::printf("another scene: best zncc %.3f of %d hypotheses\n", r.best.zncc, r.hypotheses);
  for (const auto& t : r.tried)
    std::printf("   tried %7.1f deg x%.3f -> zncc %.3f%s %s\n", t.rotation_deg, t.scale, t.zncc,
                t.refined ? " (refined)" : "", t.failure);
  EXPECT_FALSE(r.accepted);
}

}  // namespace
}  // namespace msvs
