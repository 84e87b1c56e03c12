// Synthetic scenes: deterministic, distinct per seed, spectrally plausible, bands not linear copies.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <set>

#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/scene.hpp"
#include "test_util.hpp"

namespace msvs {
namespace {

TEST(Spectra, VegetationHasRedEdgeAndNirPlateau) {
  const double red = band_integrate(Material::kVegetation, 0, 670, 35);
  const double green = band_integrate(Material::kVegetation, 0, 570, 40);
  const double nir = band_integrate(Material::kVegetation, 0, 820, 30);
  EXPECT_LT(red, green);
  EXPECT_GT(nir, 5 * red);
  EXPECT_GT(nir, 0.4);
  const double nir2 = band_integrate(Material::kVegetation, 0, 870, 30);
  EXPECT_NEAR(nir, nir2, 0.03);  // plateau
}

TEST(Spectra, SkyFallsWithWavelengthAndSoilRises) {
  EXPECT_GT(band_integrate(Material::kSky, 0, 430, 55), 3 * band_integrate(Material::kSky, 0, 870, 30));
  EXPECT_LT(band_integrate(Material::kSoil, 0, 430, 55), band_integrate(Material::kSoil, 0, 870, 30));
}

TEST(Spectra, BandIntegrationOfAFlatSpectrumIsExact) {
  // Asphalt A is affine in wavelength: a symmetric band response integrates to its centre value.
  EXPECT_NEAR(band_integrate(Material::kAsphalt, 0, 620, 35), reflectance(Material::kAsphalt, 0, 620), 1e-6);
}

class Families : public ::testing::TestWithParam<std::string> {};

TEST_P(Families, DeterministicValidAndSpectrallyRich) {
  const SceneSpec spec{GetParam(), 7, 128};
  auto a = generate_scene(spec);
  auto b = generate_scene(spec);
  ASSERT_TRUE(a.ok()) << a.error().message;
  ASSERT_TRUE(b.ok());
  EXPECT_TRUE(a.value() == b.value());
  ASSERT_EQ(a->bands(), 10);
  EXPECT_DOUBLE_EQ(a->band_info()[6].wavelength_nm, 720.0);
  for (std::size_t i = 0; i < a->size(); ++i) {
    ASSERT_GE(a->data()[i], 0.0F);
    ASSERT_LE(a->data()[i], 1.0F);
  }
  // Textured: every band has real contrast.
  for (int c = 0; c < 10; ++c) {
    double m = 0, m2 = 0;
    for (float v : a->band(c)) {
      m += static_cast<double>(v);
      m2 += static_cast<double>(v) * static_cast<double>(v);
    }
    m /= static_cast<double>(a->plane_size());
    const double sd = std::sqrt(m2 / static_cast<double>(a->plane_size()) - m * m);
    EXPECT_GT(sd, 0.02) << "band " << c;
  }
  // Not linear copies: the 10x10 band covariance has at least 3 significant eigenvalues.
  Eigen::MatrixXd X(static_cast<Eigen::Index>(a->plane_size()), 10);
  for (int c = 0; c < 10; ++c)
    for (std::size_t i = 0; i < a->plane_size(); ++i) X(static_cast<Eigen::Index>(i), c) = a->band(c)[i];
  X.rowwise() -= X.colwise().mean();
  const Eigen::MatrixXd cov = X.transpose() * X / static_cast<double>(X.rows());
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(cov);
  const auto ev = es.eigenvalues().reverse();
  EXPECT_GT(ev(1) / ev(0), 1e-2) << GetParam();
  EXPECT_GT(ev(2) / ev(0), 1e-4) << GetParam();
  // A new seed gives a new scene.
  auto other = generate_scene({GetParam(), 8, 128});
  ASSERT_TRUE(other.ok());
  EXPECT_FALSE(a.value() == other.value());
}

TEST_P(Families, RoundTripsThroughTiffAndEnvi) {
  auto a = generate_scene({GetParam(), 3, 96});
  ASSERT_TRUE(a.ok());
  for (const std::string ext : {".tif", ".img"}) {
    const std::string path = test::tmp_path("scene_" + GetParam() + ext);
    ASSERT_TRUE(write_cube(path, a.value()).ok());
    auto b = read_cube(path);
    ASSERT_TRUE(b.ok()) << b.error().message;
    EXPECT_TRUE(a.value() == b.value()) << ext;
    EXPECT_DOUBLE_EQ(b->band_info()[9].fwhm_nm, 30.0);
  }
}

INSTANTIATE_TEST_SUITE_P(All, Families, ::testing::Values("vehicle", "forest", "rocks", "field"));

TEST(Scene, UnknownFamilyAndBadSize) {
  auto r = generate_scene({"desert", 1, 64});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("unknown family 'desert'"), std::string::npos);
  EXPECT_FALSE(generate_scene({"rocks", 1, 4}).ok());
}

TEST(Scene, DatasetSplitIs20_5_5WithoutSharedScenes) {
  const auto d = dataset_split(64);
  EXPECT_EQ(d.train.size(), 20U);
  EXPECT_EQ(d.validation.size(), 5U);
  EXPECT_EQ(d.test.size(), 5U);
  std::set<std::pair<std::string, std::uint64_t>> seen;
  std::set<std::string> fams;
  for (const auto* part : {&d.train, &d.validation, &d.test})
    for (const auto& s : *part) {
      EXPECT_TRUE(seen.insert({s.family, s.seed}).second);
      fams.insert(s.family);
    }
  EXPECT_EQ(fams.size(), 4U);
}

}  // namespace
}  // namespace msvs
