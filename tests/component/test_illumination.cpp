// Illumination (drivers/illumination.hpp) and the law's photometric compensation (control/dvs.hpp):
// the light model against its definition (Planck ratios, exposure, shadow area, vignetting), and the
// compensated DVS step against the uncompensated one on images whose light alone differs.
#include <gtest/gtest.h>

#include <cmath>

#include "msvs/control/dvs.hpp"
#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sim_camera.hpp"
#include "msvs/fusion/gradient.hpp"

namespace msvs {
namespace {

TEST(Illumination, SpecsParseByNameAndBadOnesAreNamed) {
  auto a = parse_illumination("4000K,exposure=0.5,shadow=0.3@30,vignetting=0.2");
  ASSERT_TRUE(a) << a.error().message;
  EXPECT_EQ(a->cct_k, 4000);
  EXPECT_EQ(a->exposure, 0.5);
  EXPECT_EQ(a->shadow_coverage, 0.3);
  EXPECT_EQ(a->shadow_angle_deg, 30);
  EXPECT_EQ(a->vignetting, 0.2);
  auto o = parse_illumination("overcast");
  ASSERT_TRUE(o);
  EXPECT_EQ(o->sky_fraction, 1.0);
  EXPECT_TRUE(parse_illumination("")->neutral());
  for (const char* bad : {"exposur=2", "cct=abc", "exposure=0", "shadow=2", "12K", "sunny", "vignetting=1"}) {
    auto r = parse_illumination(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_NE(r.error().message.find(bad), std::string::npos) << r.error().message;
  }
  EXPECT_NE(parse_illumination("exposur=2").error().message.find("unknown key 'exposur'"), std::string::npos);
}

TEST(Illumination, BandGainsFollowPlanckAndTheShadeIsBluer) {
  const auto bands = toucan_bands();
  const BandGains eq = band_gains(Illumination{}, bands);
  for (float g : eq.lit) EXPECT_FLOAT_EQ(g, 1.0F);
  Illumination warm, cool;
  warm.cct_k = 4000;
  cool.cct_k = 10000;
  warm.sky_fraction = cool.sky_fraction = 0;
  const BandGains w = band_gains(warm, bands), c = band_gains(cool, bands);
  double mw = 0;
  for (float g : w.lit) mw += static_cast<double>(g);
  EXPECT_NEAR(mw / static_cast<double>(bands.size()), 1.0, 1e-6) << "normalised to a band mean of 1";
  // Planck: a 4000 K source is redder than a 10000 K one; the 870 nm / 430 nm ratio is Planck's.
  const double ratio_w = static_cast<double>(w.lit.back() / w.lit.front());
  const double ratio_c = static_cast<double>(c.lit.back() / c.lit.front());
  EXPECT_GT(ratio_w, 2.0);
  EXPECT_LT(ratio_c, 1.0);
  EXPECT_NEAR(ratio_w, planck(870, 4000) / planck(430, 4000), 0.1 * ratio_w);
  // Sun 5000 K, sky 15000 K: the shade (sky only) is bluer than the lit part.
  Illumination day;
  day.cct_k = 5000;
  const BandGains d = band_gains(day, bands);
  EXPECT_GT(d.shade.front() / d.lit.front(), d.shade.back() / d.lit.back());
  EXPECT_LT(d.shade.back(), d.lit.back());
}

PlanarTarget grey_target(float v) {
  PlanarTarget t;
  t.texture = Cube(2, 200, 200);
  t.texture.band_info() = {toucan_bands()[0], toucan_bands()[9]};
  for (int b = 0; b < 2; ++b)
    for (int y = 0; y < 200; ++y)
      for (int x = 0; x < 200; ++x) t.texture.at(b, y, x) = v;
  return t;
}

TEST(Illumination, TheSimulatedCameraAppliesExposureShadowAndVignetting) {
  const PlanarTarget target = grey_target(0.5F);
  const Intrinsics cam{200, 200, 50, 50, 100, 100};  // px py u0 v0 width height
  SimCamera sc(cam, &target);
  sc.set_pose(make_pose({0, 0, 2.0}, {0, 0, 0}));  // the whole 1 m target in view, fronto-parallel
  Cube c;
  Mask m;
  sc.render(c, m);
  EXPECT_FLOAT_EQ(c.at(0, 50, 50), 0.5F) << "the default light leaves the reflectance as it is";
  Illumination il;
  il.exposure = 0.5;
  sc.set_illumination(il);
  sc.render(c, m);
  EXPECT_FLOAT_EQ(c.at(0, 50, 50), 0.25F);
  // A shadow over 30 % of the target's width (equal energy, 20 % sky): those pixels get 0.2 of the light.
  il = Illumination{};
  il.shadow_coverage = 0.3;
  il.shadow_softness_m = 0.01;
  sc.set_illumination(il);
  sc.render(c, m);
  int on_target = 0, shaded = 0;
  for (int y = 0; y < 100; ++y)
    for (int x = 0; x < 100; ++x) {
      if (m(y, x) == 0) continue;
      ++on_target;
      shaded += c.at(0, y, x) < 0.2F ? 1 : 0;
    }
  EXPECT_NEAR(static_cast<double>(shaded) / on_target, 0.3, 0.03);
  EXPECT_NEAR(c.at(0, 50, 95), 0.1F, 1e-5) << "shade: sky light only (0.2 of it)";
  // Vignetting: 1 - k r^2, r = 1 at the corners (closer: the whole view on the target).
  il = Illumination{};
  il.vignetting = 0.4;
  sc.set_illumination(il);
  sc.set_pose(make_pose({0, 0, 1.0}, {0, 0, 0}));
  sc.render(c, m);
  ASSERT_EQ(m(0, 0), 1);
  EXPECT_NEAR(c.at(0, 50, 50), 0.5F, 1e-6);
  EXPECT_NEAR(c.at(0, 0, 0), 0.5F * 0.6F, 1e-3);
}

// A smooth texture seen from a pose near the reference's, under two lights.
struct Views {
  Image ref, cur, gu, gv;
};
Views views(const Illumination& run, double dx) {
  PlanarTarget t;
  t.texture = Cube(1, 400, 400);
  t.texture.band_info() = {toucan_bands()[4]};
  for (int y = 0; y < 400; ++y)
    for (int x = 0; x < 400; ++x)
      t.texture.at(0, y, x) = static_cast<float>(0.5 + 0.2 * std::sin(x * 0.05) * std::cos(y * 0.043) +
                                                 0.1 * std::sin((x + 2 * y) * 0.021));
  t.width_m = t.height_m = 0.8;
  const Intrinsics cam{300, 300, 80, 60, 160, 120};
  SimCamera sc(cam, &t);
  auto grab = [&](Image& out) {
    Cube c;
    Mask m;
    sc.render(c, m);
    out = Image(c.width(), c.height());
    std::copy(c.band(0).begin(), c.band(0).end(), out.data());
  };
  Views v;
  sc.set_pose(make_pose({0, 0, 0.9}, {0, 0, 0}));
  grab(v.ref);
  gradients(v.ref.view(), v.gu, v.gv);
  sc.set_pose(make_pose({dx, 0, 0.9}, {0, 0, 0}));
  sc.set_illumination(run);
  grab(v.cur);
  return v;
}

Vec6 delta(const Views& v, Photometric p) {
  DvsConfig cfg;
  cfg.cam = {300, 300, 80, 60, 160, 120};
  cfg.plane = {{0, 0, 1}, 0.9};
  cfg.photometric = p;
  Dvs dvs;
  EXPECT_TRUE(dvs.configure(cfg).ok());
  EXPECT_TRUE(dvs.set_reference(v.ref.view(), v.gu.view(), v.gv.view(), nullptr).ok());
  DvsStep s;
  EXPECT_TRUE(dvs.step(v.cur.view(), v.gu.view(), v.gv.view(), nullptr, 0, 1.0, s).ok());
  return s.delta;
}

TEST(PhotometricCompensation, AGlobalGainChangeLeavesTheNormalisedStepAsUnderTheReferenceLight) {
  const Views same = views(Illumination{}, 0.01);
  Illumination dim;
  dim.exposure = 0.5;
  const Views darker = views(dim, 0.01);
  const Vec6 truth = delta(same, Photometric::kNone);
  ASSERT_GT(truth.norm(), 1e-3);
  // Brightness constancy broken: the plain law's step is mostly the light's, not the motion's.
  EXPECT_GT((delta(darker, Photometric::kNone) - truth).norm(), 0.5 * truth.norm());
  // The normalised law takes the same step as under the reference light.
  EXPECT_LT((delta(darker, Photometric::kNormalised) - truth).norm(), 0.05 * truth.norm());
  // The local field is regularised (flat windows are not amplified): close, not exact.
  EXPECT_LT((delta(darker, Photometric::kLocal) - delta(same, Photometric::kLocal)).norm(), 0.2 * truth.norm());
}

TEST(PhotometricCompensation, TheLocalFieldAbsorbsMoreOfAShadowThanAGlobalGain) {
  Illumination shadow;
  shadow.shadow_coverage = 0.3;
  shadow.shadow_softness_m = 0.1;
  const Views sh = views(shadow, 0.01);
  const Vec6 truth = delta(views(Illumination{}, 0.01), Photometric::kLocal);
  const double err_global = (delta(sh, Photometric::kNormalised) - truth).norm();
  const double err_local = (delta(sh, Photometric::kLocal) - truth).norm();
  std::printf("step error under a 30 %% shadow: normalised %.2e, local %.2e (step %.2e)\n", err_global, err_local,
              truth.norm());
  // One step from near the goal: the penumbra left in the compensated image still pulls, less
  // than under a global gain (whole runs converge: the CLI tests and the evaluation).
  EXPECT_LT(err_local, 0.6 * err_global);
}

}  // namespace
}  // namespace msvs
