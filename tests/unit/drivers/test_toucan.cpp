// TOUCAN pipeline: cube -> synthetic mosaic -> cube round trip, wavelength order, interpolation,
// the calibration file's validation, and frame health.
#include <gtest/gtest.h>

#include <cmath>

#include "msvs/drivers/toucan.hpp"

namespace msvs {
namespace {

Cube random_cube(int C, int w, int h, std::uint32_t seed) {
  Cube c(C, w, h);
  for (std::size_t i = 0; i < c.size(); ++i) {
    seed = seed * 1664525u + 1013904223u;
    c.data()[i] = 0.05F + 0.85F * static_cast<float>(seed >> 8) / 16777216.0F;
  }
  return c;
}

TEST(Toucan, RoundTripIsExactUpToQuantisation) {
  for (int bits : {12, 16}) {
    const ToucanCalibration cal = simulated_toucan_calibration(24, bits);
    const Cube in = random_cube(10, 24, 24, 7);
    RawFrame raw;
    ASSERT_TRUE(mosaic(in, cal, raw).ok());
    EXPECT_EQ(raw.width, 96);
    Cube out;
    ASSERT_TRUE(demosaic(raw, cal, {}, out).ok());
    ASSERT_EQ(out.width(), 24);
    double maxd = 0;
    for (std::size_t i = 0; i < in.size(); ++i)
      maxd = std::max(maxd, static_cast<double>(std::abs(in.data()[i] - out.data()[i])));
    // Half an LSB through the crosstalk matrix (row sums <= 1.5).
    const double lsb = 1.0 / (cal.saturation - cal.black_level);
    EXPECT_LE(maxd, 1.5 * lsb) << bits << " bits";
    EXPECT_GT(maxd, 0.0);  // quantisation is real
  }
}

TEST(Toucan, OutputIsInWavelengthOrderAndCrosstalkMatters) {
  const ToucanCalibration cal = simulated_toucan_calibration(8, 12);
  const Cube in = random_cube(10, 8, 8, 3);
  RawFrame raw;
  ASSERT_TRUE(mosaic(in, cal, raw).ok());
  Cube out;
  ASSERT_TRUE(demosaic(raw, cal, {}, out).ok());
  for (int k = 1; k < 10; ++k)
    EXPECT_LT(out.band_info()[static_cast<std::size_t>(k - 1)].wavelength_nm,
              out.band_info()[static_cast<std::size_t>(k)].wavelength_nm);
  EXPECT_EQ(out.band_info()[0].wavelength_nm, 430.0);
  // Without the crosstalk correction the cube differs (the matrix is not the identity).
  Cube raw_cube;
  DemosaicOptions no_xt;
  no_xt.crosstalk = false;
  ASSERT_TRUE(demosaic(raw, cal, no_xt, raw_cube).ok());
  double d = 0;
  for (std::size_t i = 0; i < out.size(); ++i)
    d = std::max(d, static_cast<double>(std::abs(out.data()[i] - raw_cube.data()[i])));
  EXPECT_GT(d, 0.01);
}

TEST(Toucan, FullResolutionInterpolatesAConstantExactly) {
  const ToucanCalibration cal = simulated_toucan_calibration(6, 16);
  Cube in(10, 6, 6);
  for (int c = 0; c < 10; ++c)
    for (std::size_t i = 0; i < in.plane_size(); ++i) in.band(c)[i] = 0.1F + 0.05F * static_cast<float>(c);
  RawFrame raw;
  ASSERT_TRUE(mosaic(in, cal, raw).ok());
  DemosaicOptions full;
  full.full_resolution = true;
  Cube out;
  ASSERT_TRUE(demosaic(raw, cal, full, out).ok());
  ASSERT_EQ(out.width(), 24);
  for (int c = 0; c < 10; ++c)
    for (std::size_t i = 0; i < out.plane_size(); ++i)
      ASSERT_NEAR(out.band(c)[i], 0.1F + 0.05F * static_cast<float>(c), 1e-4);
}

TEST(Toucan, SaturationMaskAndTruncatedFrames) {
  const ToucanCalibration cal = simulated_toucan_calibration(4, 12);
  Cube in = random_cube(10, 4, 4, 1);
  RawFrame raw;
  ASSERT_TRUE(mosaic(in, cal, raw).ok());
  raw.pixels[static_cast<std::size_t>(1 * 4 * raw.width + 2 * 4)] = 4095;  // band-pixel (1, 2), cell (0,0)
  Cube out;
  Mask sat;
  ASSERT_TRUE(demosaic(raw, cal, {}, out, &sat).ok());
  EXPECT_EQ(sat(1, 2), 0);
  EXPECT_EQ(sat(0, 0), 1);
  raw.pixels.resize(raw.pixels.size() / 2);
  const Status st = demosaic(raw, cal, {}, out);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.error().message.find("truncated"), std::string::npos);
}

const char* kGood = R"(format = 1
unit = "CMS22050258"
[sensor]
width = 16
height = 16
bit_depth = 12
black_level = 64
saturation = 4095
[mosaic]
macro_width = 4
macro_height = 4
cells = [0,1,2,3, 4,5,6,7, 8,9,-1,-1, -1,-1,-1,-1]
[bands]
centre_nm = [434, 482, 519, 571, 616, 670, 723, 777, 823, 878]
fwhm_nm = [63, 46, 41, 36, 35, 33, 32, 30, 31, 28]
)";

std::string with(const std::string& from, const std::string& to) {
  std::string s = kGood;
  const auto p = s.find(from);
  if (p != std::string::npos) s.replace(p, from.size(), to);
  return s;
}

TEST(ToucanCalibrationFile, ParsesTheDocumentedFormat) {
  auto c = parse_toucan_calibration(kGood, "unit.toml");
  ASSERT_TRUE(c.ok()) << c.error().message;
  EXPECT_EQ(c->unit, "CMS22050258");
  EXPECT_EQ(c->layout.band_width(c->width), 4);
  EXPECT_EQ(c->bands[9].wavelength_nm, 878.0);
  EXPECT_TRUE(c->crosstalk.empty());
}

TEST(ToucanCalibrationFile, ClearErrors) {
  struct Case {
    std::string text, expect;
  } cases[] = {
      {with("format = 1", "format = 2"), "'format' must be 1"},
      {with("bit_depth = 12", "bit_depth = 12\nexposure = 3"), "unknown key 'exposure' in [sensor]"},
      {with("cells = [0,1,2,3,", "cells = [0,1,2,"), "cells has 15 entries"},
      {with("cells = [0,1,2,3,", "cells = [0,1,1,3,"), "channel 1 appears 2 times"},
      {with("centre_nm = [434,", "centre_nm = [434, 500,"), "same, non-zero length"},
      {std::string(kGood) + "[correction]\ncrosstalk = [1, 2]\n", "crosstalk has 2 values, need 100"},
      {with("unit = \"CMS22050258\"", "unit = "), "unit.toml:2"},
      {with("black_level = 64", "black_level = 5000"), "black_level must be below saturation"},
  };
  for (const Case& k : cases) {
    auto c = parse_toucan_calibration(k.text, "unit.toml");
    ASSERT_FALSE(c.ok()) << k.expect;
    EXPECT_NE(c.error().message.find(k.expect), std::string::npos) << c.error().message;
    EXPECT_EQ(c.error().message.rfind("unit.toml", 0), 0u) << "the message names the file";
  }
}

TEST(FrameHealth, CountsDropsDuplicatesTruncatedLateAndSaturated) {
  FrameHealth h(50'000'000, 0.01);
  RawFrame f;
  f.width = 8;
  f.height = 8;
  f.pixels.assign(64, 100);
  f.sequence = 1;
  f.timestamp_ns = 1'000'000'000;
  EXPECT_EQ(h.check(f, f.timestamp_ns + 1'000'000, 8, 8), FrameVerdict::kGood);
  EXPECT_EQ(h.check(f, f.timestamp_ns + 2'000'000, 8, 8), FrameVerdict::kDuplicate);
  f.sequence = 5;  // 2, 3, 4 lost
  EXPECT_EQ(h.check(f, f.timestamp_ns + 1'000'000, 8, 8), FrameVerdict::kGood);
  EXPECT_EQ(h.counters().dropped, 3u);
  f.sequence = 6;
  EXPECT_EQ(h.check(f, f.timestamp_ns + 80'000'000, 8, 8), FrameVerdict::kStale);
  f.sequence = 7;
  f.pixels.resize(40);
  EXPECT_EQ(h.check(f, f.timestamp_ns, 8, 8), FrameVerdict::kTruncated);
  EXPECT_EQ(h.check_saturation(5, 100), FrameVerdict::kSaturated);
  EXPECT_EQ(h.check_saturation(0, 100), FrameVerdict::kGood);
  const auto& c = h.counters();
  EXPECT_EQ(c.frames, 5u);
  EXPECT_EQ(c.duplicated, 1u);
  EXPECT_EQ(c.late, 1u);
  EXPECT_EQ(c.truncated, 1u);
  EXPECT_EQ(c.saturated, 1u);
}

}  // namespace
}  // namespace msvs
