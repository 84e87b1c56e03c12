// Cube files: every supported TIFF and ENVI variant round-trips bit-exactly, and every kind of bad
// file gives an error naming the file and the problem.
#include <gtest/gtest.h>
#include <tiffio.h>

#include <cmath>
#include <filesystem>

#include "msvs/drivers/cube_io.hpp"
#include "msvs/drivers/scene.hpp"
#include "test_util.hpp"

namespace msvs {
namespace {

using test::tmp_path;

// A cube whose samples are exactly representable in `type`.
Cube make_cube(SampleType type, int bands = 5, int w = 37, int h = 23) {
  Cube c(bands, w, h);
  c.sample_type = type;
  const float fs = full_scale(type);
  for (int b = 0; b < bands; ++b) {
    c.band_info()[static_cast<std::size_t>(b)] = {400.0 + 50.5 * b, 20.0 + b};
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const float v = std::fmod(0.013F * static_cast<float>(x * 7 + y * 13 + b * 101), 1.0F);
        c.at(b, y, x) = type == SampleType::kF32 ? v : quantise(v, type) / fs;
      }
  }
  if (type == SampleType::kI16) c.at(0, 0, 0) = -1.0F;  // the sign survives
  return c;
}

void expect_same(const Cube& a, const Cube& b) {
  ASSERT_EQ(a.bands(), b.bands());
  ASSERT_EQ(a.width(), b.width());
  ASSERT_EQ(a.height(), b.height());
  EXPECT_EQ(a.sample_type, b.sample_type);
  for (std::size_t i = 0; i < a.size(); ++i) ASSERT_EQ(a.data()[i], b.data()[i]) << "sample " << i;
  for (int c = 0; c < a.bands(); ++c) {
    EXPECT_DOUBLE_EQ(a.band_info()[static_cast<std::size_t>(c)].wavelength_nm,
                     b.band_info()[static_cast<std::size_t>(c)].wavelength_nm);
    EXPECT_DOUBLE_EQ(a.band_info()[static_cast<std::size_t>(c)].fwhm_nm,
                     b.band_info()[static_cast<std::size_t>(c)].fwhm_nm);
  }
}

struct TiffCase {
  SampleType type;
  TiffPlanar planar;
  TiffCompression comp;
};

class TiffRoundTrip : public ::testing::TestWithParam<TiffCase> {};

TEST_P(TiffRoundTrip, BitExact) {
  const auto p = GetParam();
  const Cube c = make_cube(p.type);
  CubeWriteOptions o;
  o.planar = p.planar;
  o.compression = p.comp;
  const std::string path =
      tmp_path("rt_" + std::string(to_string(p.type)) + std::to_string(static_cast<int>(p.planar)) +
               std::to_string(static_cast<int>(p.comp)) + ".tif");
  ASSERT_TRUE(write_tiff(path, c, o).ok());
  auto r = read_cube(path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  expect_same(c, r.value());
}

INSTANTIATE_TEST_SUITE_P(
    AllLayouts, TiffRoundTrip,
    ::testing::Values(TiffCase{SampleType::kU8, TiffPlanar::kContiguous, TiffCompression::kNone},
                      TiffCase{SampleType::kU8, TiffPlanar::kSeparate, TiffCompression::kDeflate},
                      TiffCase{SampleType::kU16, TiffPlanar::kContiguous, TiffCompression::kLzw},
                      TiffCase{SampleType::kU16, TiffPlanar::kSeparate, TiffCompression::kNone},
                      TiffCase{SampleType::kI16, TiffPlanar::kContiguous, TiffCompression::kDeflate},
                      TiffCase{SampleType::kF32, TiffPlanar::kContiguous, TiffCompression::kDeflate},
                      TiffCase{SampleType::kF32, TiffPlanar::kSeparate, TiffCompression::kLzw}));

TEST(Tiff, ReadsTiledFilesWrittenByLibtiff) {
  // A tiled, planar, deflate file written with libtiff directly (not through our writer).
  const std::string path = tmp_path("tiled.tif");
  const int w = 40, h = 24, spp = 3;
  {
    TIFF* t = TIFFOpen(path.c_str(), "w");
    ASSERT_NE(t, nullptr);
    TIFFSetField(t, TIFFTAG_IMAGEWIDTH, w);
    TIFFSetField(t, TIFFTAG_IMAGELENGTH, h);
    TIFFSetField(t, TIFFTAG_SAMPLESPERPIXEL, spp);
    TIFFSetField(t, TIFFTAG_BITSPERSAMPLE, 16);
    TIFFSetField(t, TIFFTAG_PLANARCONFIG, PLANARCONFIG_SEPARATE);
    TIFFSetField(t, TIFFTAG_PHOTOMETRIC, PHOTOMETRIC_MINISBLACK);
    TIFFSetField(t, TIFFTAG_COMPRESSION, COMPRESSION_ADOBE_DEFLATE);
    TIFFSetField(t, TIFFTAG_TILEWIDTH, 16);
    TIFFSetField(t, TIFFTAG_TILELENGTH, 16);
    std::vector<std::uint16_t> tile(16 * 16);
    for (int s = 0; s < spp; ++s)
      for (int ty = 0; ty < h; ty += 16)
        for (int tx = 0; tx < w; tx += 16) {
          for (int y = 0; y < 16; ++y)
            for (int x = 0; x < 16; ++x)
              tile[static_cast<std::size_t>(y * 16 + x)] =
                  static_cast<std::uint16_t>(1000 * s + (ty + y) * 41 + tx + x);
          ASSERT_GE(TIFFWriteTile(t, tile.data(), static_cast<std::uint32_t>(tx), static_cast<std::uint32_t>(ty), 0,
                                  static_cast<std::uint16_t>(s)),
                    0);
        }
    TIFFClose(t);
  }
  auto r = read_tiff(path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->bands(), 3);
  EXPECT_EQ(r->sample_type, SampleType::kU16);
  EXPECT_FLOAT_EQ(r->at(2, 19, 33), static_cast<float>(2000 + 19 * 41 + 33) / 65535.0F);
}

TEST(Tiff, TruncatedFileNamesFileAndProblem) {
  const std::string path = tmp_path("trunc.tif");
  CubeWriteOptions o;
  o.compression = TiffCompression::kNone;
  ASSERT_TRUE(write_tiff(path, make_cube(SampleType::kU16, 4, 64, 64), o).ok());
  test::truncate_file(path, std::filesystem::file_size(path) / 2);
  auto r = read_cube(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find(path), std::string::npos) << r.error().message;
  EXPECT_EQ(exit_code(r.error()), 2);
}

TEST(Tiff, CorruptMagic) {
  const std::string path = tmp_path("corrupt.tif");
  ASSERT_TRUE(write_tiff(path, make_cube(SampleType::kU8)).ok());
  test::flip_byte(path, 0);
  auto r = read_cube(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("cannot open as TIFF"), std::string::npos) << r.error().message;
}

TEST(Tiff, InconsistentWavelengthCount) {
  const std::string path = tmp_path("badwl.tif");
  Cube c = make_cube(SampleType::kU8, 3, 8, 8);
  ASSERT_TRUE(write_tiff(path, c).ok());
  // Rewrite the description with two wavelengths for three bands.
  TIFF* t = TIFFOpen(path.c_str(), "r+");
  ASSERT_NE(t, nullptr);
  TIFFSetField(t, TIFFTAG_IMAGEDESCRIPTION, "msvs-cube wavelength=400,500");
  TIFFRewriteDirectory(t);
  TIFFClose(t);
  auto r = read_cube(path);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("wavelengths for 3 bands"), std::string::npos) << r.error().message;
}

struct EnviCase {
  SampleType type;
  EnviInterleave il;
  bool big_endian;
};
class EnviRoundTrip : public ::testing::TestWithParam<EnviCase> {};

TEST_P(EnviRoundTrip, BitExact) {
  const auto p = GetParam();
  const Cube c = make_cube(p.type);
  CubeWriteOptions o;
  o.interleave = p.il;
  o.big_endian = p.big_endian;
  const std::string path = tmp_path("rt_" + std::string(to_string(p.type)) + std::to_string(static_cast<int>(p.il)) +
                                    (p.big_endian ? "be" : "le") + ".img");
  ASSERT_TRUE(write_envi(path, c, o).ok());
  auto r = read_cube(path);
  ASSERT_TRUE(r.ok()) << r.error().message;
  expect_same(c, r.value());
  // The header name works as well.
  auto r2 = read_cube(path.substr(0, path.size() - 4) + ".hdr");
  ASSERT_TRUE(r2.ok()) << r2.error().message;
  expect_same(c, r2.value());
}

INSTANTIATE_TEST_SUITE_P(AllLayouts, EnviRoundTrip,
                         ::testing::Values(EnviCase{SampleType::kU8, EnviInterleave::kBsq, false},
                                           EnviCase{SampleType::kU8, EnviInterleave::kBip, false},
                                           EnviCase{SampleType::kI16, EnviInterleave::kBil, true},
                                           EnviCase{SampleType::kU16, EnviInterleave::kBip, true},
                                           EnviCase{SampleType::kU16, EnviInterleave::kBsq, false},
                                           EnviCase{SampleType::kF32, EnviInterleave::kBil, false},
                                           EnviCase{SampleType::kF32, EnviInterleave::kBsq, true}));

TEST(Envi, ReadsHandWrittenHeaderWithMicrometres) {
  const std::string hdr = tmp_path("hand.hdr");
  test::write_text(hdr,
                   "ENVI\ndescription = {\n  hand written}\nsamples = 2\nlines = 1\nbands = 2\nheader offset = 4\n"
                   "data type = 12\ninterleave = bip\nbyte order = 1\nwavelength units = Micrometers\n"
                   "wavelength = {0.43,\n 0.87}\nfwhm = {0.055, 0.03}\n");
  {
    std::ofstream f(tmp_path("hand.img"), std::ios::binary);
    const unsigned char bytes[] = {9, 9, 9, 9, 0x00, 0x01, 0xFF, 0xFF, 0x80, 0x00, 0x00, 0x00};
    f.write(reinterpret_cast<const char*>(bytes), sizeof bytes);
  }
  auto r = read_cube(hdr);
  ASSERT_TRUE(r.ok()) << r.error().message;
  EXPECT_EQ(r->bands(), 2);
  EXPECT_FLOAT_EQ(r->at(0, 0, 0), 1.0F / 65535.0F);
  EXPECT_FLOAT_EQ(r->at(1, 0, 0), 1.0F);
  EXPECT_FLOAT_EQ(r->at(0, 0, 1), 32768.0F / 65535.0F);
  EXPECT_NEAR(r->band_info()[1].wavelength_nm, 870.0, 1e-9);
  EXPECT_NEAR(r->band_info()[0].fwhm_nm, 55.0, 1e-9);
}

class EnviBad : public ::testing::Test {
 protected:
  // One pair of files per test: ctest runs tests as parallel processes.
  std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
  std::string hdr = tmp_path("bad_" + name + ".hdr");
  std::string img = tmp_path("bad_" + name + ".img");
  void SetUp() override { ASSERT_TRUE(write_envi(img, make_cube(SampleType::kU16, 3, 10, 10)).ok()); }
  std::string error_of(const std::string& p) {
    auto r = read_cube(p);
    EXPECT_FALSE(r.ok());
    return r.ok() ? std::string() : r.error().message;
  }
  void replace_in_header(const std::string& from, const std::string& to) {
    std::ifstream in(hdr);
    std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto pos = s.find(from);
    ASSERT_NE(pos, std::string::npos);
    s.replace(pos, from.size(), to);
    test::write_text(hdr, s);
  }
};

TEST_F(EnviBad, TruncatedData) {
  test::truncate_file(img, 100);
  const auto e = error_of(img);
  EXPECT_NE(e.find("truncated"), std::string::npos) << e;
  EXPECT_NE(e.find(img), std::string::npos) << e;
}
TEST_F(EnviBad, TooLongData) {
  test::truncate_file(img, 3 * 10 * 10 * 2 + 7);
  EXPECT_NE(error_of(img).find("inconsistent"), std::string::npos);
}
TEST_F(EnviBad, MissingField) {
  replace_in_header("lines = 10\n", "");
  const auto e = error_of(hdr);
  EXPECT_NE(e.find("missing required field 'lines'"), std::string::npos) << e;
}
TEST_F(EnviBad, UnsupportedDataType) {
  replace_in_header("data type = 12", "data type = 5");
  EXPECT_NE(error_of(hdr).find("unsupported data type 5"), std::string::npos);
}
TEST_F(EnviBad, BadInterleave) {
  replace_in_header("interleave = bsq", "interleave = bsx");
  EXPECT_NE(error_of(hdr).find("unknown interleave 'bsx'"), std::string::npos);
}
TEST_F(EnviBad, WavelengthCountMismatch) {
  replace_in_header("wavelength = {", "wavelength = {300, ");
  EXPECT_NE(error_of(hdr).find("'wavelength' lists 4 values for 3 bands"), std::string::npos);
}
TEST_F(EnviBad, NotAnEnviHeader) {
  test::write_text(hdr, "NOPE\nsamples = 1\n");
  EXPECT_NE(error_of(hdr).find("not an ENVI header"), std::string::npos);
}
TEST_F(EnviBad, NonIntegerField) {
  replace_in_header("samples = 10", "samples = ten");
  EXPECT_NE(error_of(hdr).find("'samples' is not an integer"), std::string::npos);
}
TEST_F(EnviBad, UnterminatedBrace) {
  test::write_text(hdr, "ENVI\nsamples = 10\nlines = 10\nbands = 3\ndata type = 12\nwavelength = {1, 2\n");
  EXPECT_NE(error_of(hdr).find("unterminated"), std::string::npos);
}
TEST_F(EnviBad, MissingHeader) {
  std::filesystem::remove(hdr);
  EXPECT_NE(error_of(img).find("ENVI header not found"), std::string::npos);
}

TEST(CubeFile, MissingFileAndUnknownExtension) {
  auto r = read_cube("/nonexistent/x.tif");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("no such file"), std::string::npos);
  EXPECT_FALSE(write_cube(tmp_path("x.jpg"), make_cube(SampleType::kU8)).ok());
}

TEST(CubeView, BandViewIsAZeroCopyWindow) {
  Cube c = make_cube(SampleType::kF32, 3, 8, 4);
  auto v = c.band_view(2);
  EXPECT_EQ(v.data, c.data() + 2 * 32);
  v(1, 3) = 0.25F;
  EXPECT_EQ(c.at(2, 1, 3), 0.25F);
}

}  // namespace
}  // namespace msvs
