// Real data no one here wrote: Landsat 7 ETM+ L7_ETMs.tif from Debian's r-cran-stars (fetched by
// scripts/fetch-data.sh). Expected values were recorded from a first careful read and cross-checked
// against OpenCV's TIFF reader (see README "Data").
#include <gtest/gtest.h>

#include <array>
#include <filesystem>

#include "msvs/drivers/cube_io.hpp"
#include "test_util.hpp"

namespace msvs {
namespace {

const std::string kL7 = std::string(MSVS_DATA_DIR) + "/stars/usr/lib/R/site-library/stars/tif/L7_ETMs.tif";

struct Stat {
  int min, max;
  double mean;
};
#include "l7_expected.inc"

class L7 : public ::testing::Test {
 protected:
  void SetUp() override { ASSERT_TRUE(std::filesystem::exists(kL7)) << kL7 << " missing: run scripts/fetch-data.sh"; }
};

TEST_F(L7, DimensionsAndSampleType) {
  auto r = read_cube(kL7);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->bands(), 6);
  EXPECT_EQ(r->width(), 349);
  EXPECT_EQ(r->height(), 352);
  EXPECT_EQ(r->sample_type, SampleType::kU8);
}

TEST_F(L7, PerBandStatistics) {
  auto r = read_cube(kL7);
  ASSERT_TRUE(r.ok());
  for (int b = 0; b < 6; ++b) {
    int lo = 255, hi = 0;
    double sum = 0;
    for (float v : r->band(b)) {
      const int q = static_cast<int>(std::lround(v * 255.0F));
      lo = std::min(lo, q);
      hi = std::max(hi, q);
      sum += q;
    }
    const auto& e = kExpected[static_cast<std::size_t>(b)];
    EXPECT_EQ(lo, e.min) << "band " << b;
    EXPECT_EQ(hi, e.max) << "band " << b;
    EXPECT_NEAR(sum / static_cast<double>(r->plane_size()), e.mean, 1e-6) << "band " << b;
  }
}

TEST_F(L7, RoundTripsThroughTiffAndEnviBitExactly) {
  auto r = read_cube(kL7);
  ASSERT_TRUE(r.ok());
  for (const std::string ext : {".tif", ".img"}) {
    const std::string path = test::tmp_path("l7_copy" + ext);
    ASSERT_TRUE(write_cube(path, r.value()).ok());
    auto back = read_cube(path);
    ASSERT_TRUE(back.ok()) << back.error().message;
    EXPECT_TRUE(r.value() == back.value()) << ext;
    EXPECT_EQ(back->sample_type, SampleType::kU8) << ext;
  }
}

TEST_F(L7, TruncatedCopyIsRejectedNamingTheFile) {
  const std::string path = test::tmp_path("l7_trunc.tif");
  std::filesystem::copy_file(kL7, path, std::filesystem::copy_options::overwrite_existing);
  test::truncate_file(path, std::filesystem::file_size(kL7) / 3);
  auto r = read_cube(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find(path), std::string::npos) << r.error().message;
}

}  // namespace
}  // namespace msvs
