// Illumination (drivers/illumination.hpp) and the law's photometric compensation (control/dvs.hpp):
// the light model against its definition (Planck ratios, exposure, shadow area, vignetting), and the
// compensated DVS step against the uncompensated one on images whose light alone differs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "msvs/control/dvs.hpp"
#include "msvs/drivers/illumination.hpp"
#include "msvs/drivers/scene.hpp"
#include "msvs/drivers/sensor_model.hpp"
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

TEST(Illumination, AFaceOnCubeTakesTheLightsGainsAndItsShadowOnTheShadedSide) {
  Cube cube(static_cast<int>(kToucanCentresNm.size()), 64, 64);
  cube.band_info() = toucan_bands();
  std::fill(cube.data(), cube.data() + cube.size(), 0.5F);
  auto il = parse_illumination("6500K,exposure=0.5,shadow=0.25@0,softness=0.01");
  ASSERT_TRUE(il);
  illuminate(cube, il.value());
  const BandGains g = band_gains(il.value(), cube.band_info());
  const std::size_t lit = 32 * 64 + 4, shaded = 32 * 64 + 60;  // x = 4 (lit), x = 60 (in the shadow's 25 %)
  for (int c = 0; c < cube.bands(); ++c) {
    EXPECT_NEAR(cube.band(c)[lit], 0.5F * g.lit[static_cast<std::size_t>(c)], 1e-6) << c;
    EXPECT_NEAR(cube.band(c)[shaded], 0.5F * g.shade[static_cast<std::size_t>(c)], 1e-6) << c;
  }
  // Sky light only: the shaded side is bluer (430 nm over 870 nm) than the lit side.
  EXPECT_GT(cube.band(0)[shaded] / cube.band(9)[shaded], 1.2F * cube.band(0)[lit] / cube.band(9)[lit]);
}

TEST(SensorModel, TheBlueAndNearInfraredBandsAreTheLeastSensitive) {
  const std::vector<double> s = band_sensitivity(toucan_bands());
  ASSERT_EQ(s.size(), 10U);
  EXPECT_DOUBLE_EQ(*std::max_element(s.begin(), s.end()), 1.0);
  for (std::size_t b = 2; b < 8; ++b) {
    EXPECT_GT(s[b], s[0]) << b;
    EXPECT_GT(s[b], s[9]) << b;
  }
  EXPECT_LT(s[9], 0.3);
  EXPECT_LT(s[0], 0.5);
  auto m = parse_sensor("toucan");
  ASSERT_TRUE(m);
  EXPECT_EQ(m->electrons, 400);
  EXPECT_FALSE(parse_sensor("none")->enabled());
  for (const char* bad : {"toucan,electrons=-1", "toucan,gain=2", "cmv4000", "toucan,read=x"}) {
    auto r = parse_sensor(bad);
    ASSERT_FALSE(r) << bad;
    EXPECT_NE(r.error().message.find(bad), std::string::npos) << r.error().message;
  }
}

// The reading's mean and variance per band against Poisson(v e s) + N(0, r^2), calibrated by e s.
TEST(SensorModel, ShotAndReadNoiseHaveTheirVarianceInEveryBand) {
  // Above and below the Poisson draw's switch (30 e-); the low light without read noise and at 0.3,
  // where neither the clip at 0 nor the well's clip cuts the distribution.
  struct Case {
    double electrons, read;
    float value;
  };
  for (const Case k : {Case{400, 3, 0.5F}, Case{40, 0, 0.3F}}) {
    const double electrons = k.electrons, v0 = static_cast<double>(k.value);
    Cube cube(10, 128, 128);
    cube.band_info() = toucan_bands();
    std::fill(cube.data(), cube.data() + cube.size(), k.value);
    SensorModel m{electrons, k.read};
    const std::vector<double> s = band_sensitivity(cube.band_info());
    GaussianRng rng(7);
    add_sensor_noise(cube, m, s, rng);
    std::vector<double> snr;
    for (int c = 0; c < cube.bands(); ++c) {
      double sum = 0, sq = 0;
      for (float v : cube.band(c)) {
        sum += static_cast<double>(v);
        sq += static_cast<double>(v) * static_cast<double>(v);
      }
      const double n = static_cast<double>(cube.plane_size()), mean = sum / n, var = sq / n - mean * mean;
      const double full = electrons * s[static_cast<std::size_t>(c)];
      const double want = (v0 * full + k.read * k.read) / (full * full);
      EXPECT_NEAR(mean, v0, 4 * std::sqrt(want / n) + 0.002) << electrons << " e-, band " << c;
      EXPECT_NEAR(var / want, 1.0, 0.06) << electrons << " e-, band " << c;
      snr.push_back(mean / std::sqrt(var));
    }
    EXPECT_GT(snr[3], 1.8 * snr[9]) << "570 nm against 870 nm";
  }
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
