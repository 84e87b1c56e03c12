// DVS: the interaction rows against finite differences of rendered images, the LM law against a
// hand-solved case, the adaptive gain against its formula.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "msvs/control/adaptive_gain.hpp"
#include "msvs/control/dvs.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/fusion.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {
namespace {

// A smooth single-band texture (finite differences need a smooth image).
PlanarTarget smooth_target() {
  PlanarTarget t;
  t.texture = Cube(1, 400, 400);
  for (int y = 0; y < 400; ++y)
    for (int x = 0; x < 400; ++x)
      t.texture.at(0, y, x) = static_cast<float>(0.5 + 0.2 * std::sin(x * 0.05) * std::cos(y * 0.043) +
                                                 0.1 * std::sin((x + 2 * y) * 0.021));
  t.width_m = 0.8;
  t.height_m = 0.8;
  return t;
}

Image render_grey(SimCamera& cam) {
  Cube c;
  Mask m;
  cam.render(c, m);
  Image img(c.width(), c.height());
  std::copy(c.band(0).begin(), c.band(0).end(), img.data());
  return img;
}

struct RowCase {
  Pose cdMo;
  const char* name;
};

class InteractionRow : public ::testing::TestWithParam<int> {};

TEST_P(InteractionRow, MatchesFiniteDifferencesOfRenderedImages) {
  const PlanarTarget target = smooth_target();
  const Intrinsics cam{300, 300, 80, 60, 160, 120};
  // Fronto-parallel and tilted planes (planar depth 1/Z = n.(x,y,1)/d).
  const Pose cdMo = GetParam() == 0 ? make_pose({0, 0, 0.9}, {0, 0, 0})
                                    : make_pose({0.02, -0.01, 0.9}, {deg2rad(20), deg2rad(-15), deg2rad(5)});
  SimCamera sc(cam, &target);
  sc.set_pose(cdMo);
  const Image I0 = render_grey(sc);
  Image gu;
  Image gv;
  gradients(I0.view(), gu, gv);

  DvsConfig cfg;
  cfg.cam = cam;
  cfg.border = 10;
  cfg.interaction = InteractionAt::kDesired;
  Eigen::Vector3d n = cdMo.linear().col(2);
  double d = n.dot(cdMo.translation());
  if (d < 0) {
    n = -n;
    d = -d;
  }
  cfg.plane = {n, d};
  cfg.mu_initial = 0;
  cfg.mu_final = 0;
  cfg.gain = Vec6::Constant(1.0);
  Dvs dvs;
  ASSERT_TRUE(dvs.configure(cfg).ok());
  ASSERT_TRUE(dvs.set_reference(I0.view(), gu.view(), gv.view(), nullptr).ok());

  // Move the camera by a small twist xi along one DoF; the rendered image changes by L xi to first
  // order. Each DoF's predicted change must explain the observed one.
  for (int dof = 0; dof < 6; ++dof) {
    Vec6 xi = Vec6::Zero();
    xi(dof) = 2e-4;
    sc.set_pose(cdMo);
    sc.apply_velocity(xi, 1.0);
    const Image I1 = render_grey(sc);
    double num = 0;
    double den = 0;
    double cross = 0;
    double pp = 0;
    for (int v = 10; v < cam.height - 10; ++v)
      for (int u = 10; u < cam.width - 10; ++u) {
        const double pred = dvs.interaction_row(u, v, gu(v, u), gv(v, u)).dot(xi);
        const double obs = static_cast<double>(I1(v, u) - I0(v, u));
        num += (obs - pred) * (obs - pred);
        den += obs * obs;
        cross += obs * pred;
        pp += pred * pred;
      }
    EXPECT_LT(num / den, 0.02) << "dof " << dof << " plane " << GetParam();
    EXPECT_NEAR(cross / pp, 1.0, 0.05) << "dof " << dof << " plane " << GetParam();
  }
  // And the law inverts it: one Gauss-Newton step from a displaced view estimates the displacement.
  const Vec6 xi = (Vec6() << 1e-3, -1e-3, 2e-3, deg2rad(0.05), deg2rad(-0.05), deg2rad(0.1)).finished();
  sc.set_pose(cdMo);
  sc.apply_velocity(xi, 1.0);
  const Image I1 = render_grey(sc);
  DvsStep step;
  ASSERT_TRUE(dvs.step(I1.view(), gu.view(), gv.view(), nullptr, 0, 1.0, step).ok());
  for (int k = 0; k < 6; ++k) EXPECT_NEAR(step.delta(k), xi(k), 0.25 * xi.cwiseAbs().maxCoeff()) << k;
  EXPECT_NEAR(step.velocity(2), -xi(2), 2e-4);  // well-observed DoFs: tight
  EXPECT_NEAR(step.velocity(5), -xi(5), 5e-5);
  if (GetParam() == 1) {
    // The planar depth matters: on the tilted plane a constant depth explains vz much worse.
    DvsConfig flat = cfg;
    flat.plane = {{0, 0, 1}, d / n.z()};
    Dvs dflat;
    ASSERT_TRUE(dflat.configure(flat).ok());
    ASSERT_TRUE(dflat.set_reference(I0.view(), gu.view(), gv.view(), nullptr).ok());
    Vec6 vz = Vec6::Zero();
    vz(2) = 2e-4;
    sc.set_pose(cdMo);
    sc.apply_velocity(vz, 1.0);
    const Image Iz = render_grey(sc);
    double res_plane = 0;
    double res_flat = 0;
    for (int v = 10; v < cam.height - 10; ++v)
      for (int u = 10; u < cam.width - 10; ++u) {
        const double obs = static_cast<double>(Iz(v, u) - I0(v, u));
        res_plane += std::pow(obs - dvs.interaction_row(u, v, gu(v, u), gv(v, u)).dot(vz), 2);
        res_flat += std::pow(obs - dflat.interaction_row(u, v, gu(v, u), gv(v, u)).dot(vz), 2);
      }
    EXPECT_GT(res_flat, 3 * res_plane);
  }
}

INSTANTIATE_TEST_SUITE_P(Planes, InteractionRow, ::testing::Values(0, 1));

TEST(LmLaw, HandSolvedCase) {
  // A 2x... image where only two pixels carry gradient, so H and L^T e can be computed by hand.
  Intrinsics cam{100, 100, 10, 10, 21, 21};
  DvsConfig cfg;
  cfg.cam = cam;
  cfg.border = 3;
  cfg.plane = {{0, 0, 1}, 2.0};  // Z = 2
  cfg.mu_initial = 0.5;
  cfg.mu_switch_iteration = 100;
  cfg.gain = Vec6::Constant(0.5);
  Dvs dvs;
  ASSERT_TRUE(dvs.configure(cfg).ok());
  Image ref(21, 21, 0.0F);
  Image gu(21, 21, 0.0F);
  Image gv(21, 21, 0.0F);
  gu(10, 10) = 0.01F;  // at the principal point: x = y = 0 -> L = [px gu / Z, 0, 0, 0, px gu, 0]
  gv(10, 10) = 0.02F;  //                                        + [0, py gv / Z, 0, -py gv, 0, 0]
  ASSERT_TRUE(dvs.set_reference(ref.view(), gu.view(), gv.view(), nullptr).ok());
  Image cur(21, 21, 0.0F);
  cur(10, 10) = 0.1F;  // e = 0.1 at that pixel only
  DvsStep s;
  ASSERT_TRUE(dvs.step(cur.view(), gu.view(), gv.view(), nullptr, 0, 0.1, s).ok());
  // L = [0.5, 1, 0, -2, 1, 0]; H = L L^T is rank one, so diag damping decides the solution:
  // (H + mu D) delta = L e. With D = diag(L^2): delta_i = L_i e / (L_i^2 (1 + mu) + sum_{j != i} ...)
  // Solve the 6x6 system by hand in Eigen-free form via the Sherman-Morrison identity:
  // A = mu D + L L^T -> A^-1 L = D^-1 L / (mu + L^T D^-1 L) restricted to nonzero L_i.
  const double L[6] = {0.5, 1.0, 0.0, -2.0, 1.0, 0.0};
  double q = 0;
  for (double l : L)
    if (l != 0) q += 1.0;  // L^T D^-1 L = number of nonzero entries
  for (int i = 0; i < 6; ++i) {
    const double expected = L[i] != 0 ? (1.0 / L[i]) * 0.1 / (0.5 + q) : 0.0;
    EXPECT_NEAR(s.delta(i), expected, 1e-6) << i;
    EXPECT_NEAR(s.velocity(i), -0.5 * expected / 0.1, 1e-5) << i;
  }
  EXPECT_NEAR(s.sse_255, 0.1 * 0.1 * 255 * 255, 1e-3);  // e is a float
  EXPECT_EQ(s.pixels, 15U * 15U);
}

// The noise of the law's step measured on two more captures of the reference (Dvs::gradient_noise)
// predicts the spread of the steps that fresh noisy frames at the goal give: the input of the
// noise-floor filter (control/noise_floor.hpp).
TEST(GradientNoise, PredictsTheSpreadOfTheStepsAtTheGoal) {
  const PlanarTarget target = smooth_target();
  const Intrinsics cam{300, 300, 80, 60, 160, 120};
  SimCamera sc(cam, &target);
  const Pose cdMo = make_pose({0, 0, 0.9}, {0, 0, 0});
  sc.set_pose(cdMo);
  const Image clean = render_grey(sc);
  GaussianRng rng(42);
  const double var = 0.02 * 0.02;
  auto noisy = [&] {
    Cube c(1, clean.width(), clean.height());
    std::copy(clean.data(), clean.data() + clean.size(), c.data());
    add_noise(c, 0, var, rng);
    Image im(c.width(), c.height());
    std::copy(c.data(), c.data() + c.size(), im.data());
    return im;
  };
  for (const InteractionAt at : {InteractionAt::kDesired, InteractionAt::kMean}) {
    DvsConfig cfg;
    cfg.cam = cam;
    cfg.interaction = at;
    cfg.plane = {{0, 0, 1}, 0.9};
    cfg.mu_initial = cfg.mu_final = 0;
    cfg.gain = Vec6::Constant(1.0);
    Dvs dvs;
    ASSERT_TRUE(dvs.configure(cfg).ok());
    const Image ref = noisy();
    Image gu, gv;
    gradients(ref.view(), gu, gv);
    ASSERT_TRUE(dvs.set_reference(ref.view(), gu.view(), gv.view(), nullptr).ok());
    // Clean: nothing to measure.
    const Dvs::Capture same{ref.view(), gu.view(), gv.view()};
    auto none = dvs.gradient_noise(same, same, nullptr);
    ASSERT_TRUE(none.ok());
    EXPECT_EQ(none->sigma_g.norm(), 0.0);
    const Image second = noisy(), third = noisy();
    Image g2u, g2v, g3u, g3v;
    gradients(second.view(), g2u, g2v);
    gradients(third.view(), g3u, g3v);
    auto gn = dvs.gradient_noise({second.view(), g2u.view(), g2v.view()}, {third.view(), g3u.view(), g3v.view()},
                                 nullptr, 16);
    ASSERT_TRUE(gn.ok());
    EXPECT_EQ(gn->blocks, 256);
    const Mat6 R = gn->step_covariance();
    // The steps of 300 fresh frames at the goal: their spread about their mean (the reference's own
    // noise is a fixed offset).
    std::vector<Vec6> z;
    for (int k = 0; k < 300; ++k) {
      const Image cur = noisy();
      Image a, b;
      gradients(cur.view(), a, b);
      DvsStep st;
      ASSERT_TRUE(dvs.step(cur.view(), a.view(), b.view(), nullptr, 200, 0.04, st).ok());
      z.push_back(st.delta);
    }
    Vec6 m = Vec6::Zero();
    for (const auto& v : z) m += v;
    m /= static_cast<double>(z.size());
    Mat6 C = Mat6::Zero();
    for (const auto& v : z) C += (v - m) * (v - m).transpose();
    C /= static_cast<double>(z.size() - 1);
    for (int i = 0; i < 6; ++i)
      EXPECT_NEAR(std::sqrt(R(i, i)), std::sqrt(C(i, i)), 0.25 * std::sqrt(C(i, i)))
          << "DoF " << i << (at == InteractionAt::kMean ? " (mean L)" : " (L at desired)");
  }
}

// An occluder the reference does not show (a bright rectangle over 12 % of the view) at the goal
// itself: least squares reads it as motion; Tukey's weights leave it out, and the step falls back
// to what the rest of the view says (no motion). Away from the goal the robust step still points
// the same way as the plain one. The robust law refuses the desired-image interaction.
TEST(RobustDvs, AnOccluderAtTheGoalLeavesTheLaw) {
  const PlanarTarget target = smooth_target();
  const Intrinsics cam{300, 300, 80, 60, 160, 120};
  SimCamera sc(cam, &target);
  sc.set_pose(make_pose({0, 0, 0.9}, {0, 0, 0}));
  const Image ref = render_grey(sc);
  Image occluded = ref;
  for (int y = 30; y < 72; ++y)
    for (int x = 90; x < 140; ++x) occluded(y, x) = 0.95F;
  sc.set_pose(make_pose({0.01, -0.005, 0.9}, {0, 0, 2 * M_PI / 180}));
  const Image moved = render_grey(sc);
  auto step = [&](bool robust, const Image& cur) {
    DvsConfig cfg;
    cfg.cam = cam;
    cfg.interaction = InteractionAt::kMean;
    cfg.plane = {{0, 0, 1}, 0.9};
    cfg.robust = robust;
    Dvs dvs;
    EXPECT_TRUE(dvs.configure(cfg).ok());
    Image gu, gv, cu, cv;
    gradients(ref.view(), gu, gv);
    EXPECT_TRUE(dvs.set_reference(ref.view(), gu.view(), gv.view(), nullptr).ok());
    gradients(cur.view(), cu, cv);
    DvsStep st;
    EXPECT_TRUE(dvs.step(cur.view(), cu.view(), cv.view(), nullptr, 0, 0.04, st).ok());
    return st;
  };
  const DvsStep plain = step(false, occluded), robust = step(true, occluded);
  std::printf("occluder at the goal: plain |t| %.2f mm |r| %.3f deg, robust |t| %.2f mm |r| %.3f deg, inliers %.2f\n",
              1000 * plain.delta.head<3>().norm(), plain.delta.tail<3>().norm() * 180 / M_PI,
              1000 * robust.delta.head<3>().norm(), robust.delta.tail<3>().norm() * 180 / M_PI, robust.inlier_fraction);
  EXPECT_GT(plain.delta.head<3>().norm(), 1e-3);                                  // the occluder pulls the plain law
  EXPECT_LT(robust.delta.head<3>().norm(), 0.05 * plain.delta.head<3>().norm());  // and not the robust one
  EXPECT_LT(robust.inlier_fraction, 0.92);
  EXPECT_GT(robust.inlier_fraction, 0.80);
  EXPECT_GT(robust.robust_scale, 0);
  EXPECT_EQ(plain.robust_scale, 0);
  const DvsStep pm = step(false, moved), rm = step(true, moved);
  EXPECT_GT(pm.delta.normalized().dot(rm.delta.normalized()), 0.9);
  DvsConfig bad;
  bad.cam = cam;
  bad.robust = true;
  bad.interaction = InteractionAt::kDesired;
  Dvs d;
  const Status st = d.configure(bad);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("robust"), std::string::npos);
}

TEST(AdaptiveGain, MatchesVispFormula) {
  const AdaptiveGain g{4.0, 0.4, 30.0};
  for (double x : {0.0, 0.01, 0.1, 1.0, 10.0}) {
    const double expected = (4.0 - 0.4) * std::exp(-(30.0 / (4.0 - 0.4)) * x) + 0.4;
    EXPECT_DOUBLE_EQ(g(x), expected);
  }
  EXPECT_DOUBLE_EQ(g(0), 4.0);
  EXPECT_NEAR(g(1e6), 0.4, 1e-12);
  // Slope at zero.
  EXPECT_NEAR((g(1e-7) - g(0)) / 1e-7, -30.0, 1e-3);
  EXPECT_DOUBLE_EQ(AdaptiveGain::constant(0.7)(123.0), 0.7);
  EXPECT_DOUBLE_EQ(g.boost(1e6), 1.0);
  EXPECT_DOUBLE_EQ(g.boost(0), 10.0);
}

}  // namespace
}  // namespace msvs
