// Import of SILIOS' per-unit characteristics XML: bands, FWHMs and the crosstalk matrix onto our
// calibration format, with clear errors for a malformed or incomplete file.
#include <gtest/gtest.h>

#include <sstream>

#include "msvs/drivers/silios_xml.hpp"

namespace msvs {
namespace {

// A file of the vendor's structure (docs/camera.md): the nominal T4 band table, and a crosstalk
// matrix of the described shape (diagonal rising towards the NIR, small negative off-diagonal terms;
// the values are made up here).
std::string vendor_xml(const std::string& centres = "430-470-520-570-620-670-720-770-820-870",
                       int crosstalk_values = 100, const std::string& root = "characteristicsCameraCMS") {
  std::ostringstream x;
  x << "<?xml version=\"1.0\"?>\n<" << root << ">\n\t<manufacturerSN>1234567</manufacturerSN>\n"
    << "\t<siliosSN>Toucan-TEST</siliosSN>\n\t<reference>CMS-T4-C-CMO4M-USB3</reference>\n"
    << "\t<filterCentering>" << centres << "</filterCentering>\n"
    << "\t<filterFWHM>55-50-45-40-35-35-35-35-30-30</filterFWHM>\n\t<crosstalkCorrectionCoefficients>";
  for (int i = 0; i < crosstalk_values; ++i) {
    const int r = i / 10, c = i % 10;
    x << (i ? "*" : "") << (r == c ? 0.95 + 0.08 * r : -0.01 - 0.001 * ((r + c) % 7));
  }
  x << "</crosstalkCorrectionCoefficients>\n</" << root << ">\n";
  return x.str();
}

TEST(SiliosXml, ImportsBandsAndCrosstalkOntoALayout) {
  auto u = parse_silios_characteristics(vendor_xml(), "unit.xml");
  ASSERT_TRUE(u) << u.error().message;
  EXPECT_EQ(u->silios_sn, "Toucan-TEST");
  EXPECT_EQ(u->manufacturer_sn, "1234567");
  ASSERT_EQ(u->centre_nm.size(), 10u);
  EXPECT_EQ(u->centre_nm[0], 430);
  EXPECT_EQ(u->centre_nm[9], 870);
  EXPECT_EQ(u->fwhm_nm[1], 50);
  ASSERT_EQ(u->crosstalk.size(), 100u);
  EXPECT_NEAR(u->crosstalk[0], 0.95, 1e-12);
  EXPECT_NEAR(u->crosstalk[1], -0.011, 1e-12) << "a negative value after the '*' separator";
  EXPECT_NEAR(u->crosstalk[99], 0.95 + 0.72, 1e-12);

  // The layout (sensor size, mosaic) from our simulated unit, whose cells put the channels out of
  // wavelength order; the imported calibration sorts by the unit's own centres.
  const ToucanCalibration layout = simulated_toucan_calibration(64, 12);
  auto cal = calibration_from_silios(*u, layout, "unit.xml");
  ASSERT_TRUE(cal) << cal.error().message;
  EXPECT_NE(cal->unit.find("Toucan-TEST"), std::string::npos);
  EXPECT_EQ(cal->width, layout.width);
  EXPECT_EQ(cal->layout.cells, layout.layout.cells);
  EXPECT_EQ(cal->bands[3].wavelength_nm, 570);
  EXPECT_EQ(cal->crosstalk, u->crosstalk);
  for (int k = 0; k < 10; ++k) EXPECT_EQ(cal->wavelength_order[static_cast<std::size_t>(k)], k);

  // And it round-trips through our text format.
  auto back = parse_toucan_calibration(format_toucan_calibration(*cal), "written.toml");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->crosstalk, cal->crosstalk);
  EXPECT_EQ(back->layout.cells, cal->layout.cells);
  EXPECT_EQ(back->black_level, cal->black_level);
}

TEST(SiliosXml, BadFilesAreNamed) {
  auto expect_error = [](const std::string& xml, const std::string& needle) {
    auto u = parse_silios_characteristics(xml, "unit.xml");
    ASSERT_FALSE(u) << "accepted: " << xml.substr(0, 80);
    EXPECT_NE(u.error().message.find(needle), std::string::npos) << u.error().message;
    EXPECT_EQ(u.error().message.rfind("unit.xml: ", 0), 0u) << u.error().message;
  };
  expect_error(vendor_xml().substr(0, 200), "not well-formed XML");
  expect_error(vendor_xml("430-470-520-570-620-670-720-770-820-870", 99), "has 99 values, a 10x10 matrix needs 100");
  expect_error(vendor_xml("430-470-520-570-620-670-720-770-820"), "<filterCentering> has 9 bands, <filterFWHM> 10");
  expect_error(vendor_xml("430-470-5x0-570-620-670-720-770-820-870"), "value 3 '5x0' is not a number");
  expect_error(vendor_xml("430-470-520-570-620-670-720-770-820-870", 100, "somethingElse"),
               "not <characteristicsCameraCMS>");
  std::string no_fwhm = vendor_xml();
  no_fwhm.erase(no_fwhm.find("\t<filterFWHM>"), no_fwhm.find("</filterFWHM>") + 14 - no_fwhm.find("\t<filterFWHM>"));
  expect_error(no_fwhm, "<filterFWHM> is missing");

  // A unit with 10 bands onto a layout with another channel count; an implausible centre.
  auto u = parse_silios_characteristics(vendor_xml(), "unit.xml");
  ASSERT_TRUE(u);
  ToucanCalibration four = simulated_toucan_calibration(64, 12);
  four.channels = 4;
  auto c = calibration_from_silios(*u, four, "unit.xml");
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("10 bands, the layout's mosaic 4"), std::string::npos) << c.error().message;
  u->centre_nm[2] = 5200;
  c = calibration_from_silios(*u, simulated_toucan_calibration(64, 12), "unit.xml");
  ASSERT_FALSE(c);
  EXPECT_NE(c.error().message.find("implausible centre"), std::string::npos) << c.error().message;
}

}  // namespace
}  // namespace msvs
