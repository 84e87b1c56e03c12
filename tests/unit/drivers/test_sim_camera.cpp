// The simulated camera gives the controller what a real sensor gives: an image, and a validity
// mask that is a function of that image alone (saturated in every band), never of the true pose.
#include <gtest/gtest.h>

#include "msvs/drivers/sim_camera.hpp"

namespace msvs {
namespace {

PlanarTarget target(int bands, float level) {
  PlanarTarget t;
  t.texture = Cube(bands, 64, 64);
  for (int c = 0; c < bands; ++c)
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x)
        t.texture.at(c, y, x) = x < 32 ? level : 0.3F + 0.01F * static_cast<float>((x + y + c) % 7);
  t.width_m = 0.4;
  t.height_m = 0.4;
  return t;
}

// The mask recomputed from the image: 0 where every band is at full scale.
Mask mask_from_image(const Cube& c) {
  Mask m(c.width(), c.height(), 1);
  for (int y = 0; y < c.height(); ++y)
    for (int x = 0; x < c.width(); ++x) {
      bool all = true;
      for (int b = 0; b < c.bands(); ++b) all = all && c.at(b, y, x) >= 1.0F;
      m(y, x) = all ? 0 : 1;
    }
  return m;
}

const Intrinsics kCam{80, 80, 40, 30, 80, 60};

TEST(SimCamera, TheMaskIsAFunctionOfTheImageOnly) {
  const PlanarTarget t = target(3, 1.0F);  // the left half saturated in every band
  for (const Background bg : {Background::kWall, Background::kDark}) {
    SimCamera cam(kCam, &t);
    cam.set_background(bg);
    // Poses: the plane filling the view, its edge in view, the plane far off to the side, and the
    // camera facing away from it (no plane in front at all).
    for (const Pose& p : {make_pose({0, 0, 0.2}, {0, 0, 0}), make_pose({0.15, 0.1, 0.5}, {0, 0, 0.3}),
                          make_pose({3, 0, 0.5}, {0, 0, 0}), make_pose({0, 0, 0.5}, {M_PI, 0, 0})}) {
      cam.set_pose(p);
      Cube c;
      Mask m;
      cam.render(c, m);
      const Mask expect = mask_from_image(c);
      ASSERT_EQ(m.size(), expect.size());
      for (std::size_t i = 0; i < m.size(); ++i) ASSERT_EQ(m.data()[i], expect.data()[i]) << "pixel " << i;
    }
  }
}

TEST(SimCamera, BeyondThePlaneTheCameraSeesTheWallOrDarkness) {
  const PlanarTarget t = target(2, 0.6F);
  SimCamera cam(kCam, &t);
  cam.set_pose(make_pose({2.0, 0, 0.5}, {0, 0, 0}));  // 2 m to the side: only the wall in view
  Cube wall;
  Mask m;
  cam.render(wall, m);
  EXPECT_EQ(m.count(), m.size());  // every pixel valid: nothing tells where the target is
  float lo = 1, hi = 0;
  for (std::size_t i = 0; i < wall.plane_size(); ++i) {
    EXPECT_FLOAT_EQ(wall.band(0)[i], wall.band(1)[i]);  // grey: the same reflectance in every band
    lo = std::min(lo, wall.band(0)[i]);
    hi = std::max(hi, wall.band(0)[i]);
  }
  EXPECT_GT(lo, 0.4F);  // a light plaster, textured
  EXPECT_LT(hi, 0.5F);
  EXPECT_GT(hi - lo, 0.005F);
  cam.set_background(Background::kDark);
  Cube dark;
  cam.render(dark, m);
  EXPECT_EQ(m.count(), m.size());
  for (std::size_t i = 0; i < dark.size(); ++i) EXPECT_NEAR(dark.data()[i], 0.02F, 1e-6F);
  Background b{};
  EXPECT_TRUE(parse_background("wall", b));
  EXPECT_EQ(b, Background::kWall);
  EXPECT_TRUE(parse_background("dark", b));
  EXPECT_EQ(b, Background::kDark);
  EXPECT_FALSE(parse_background("mask", b));
}

}  // namespace
}  // namespace msvs
