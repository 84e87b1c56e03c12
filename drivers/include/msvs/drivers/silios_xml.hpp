// Import of SILIOS' per-unit characteristics file (the XML the vendor ships with each camera, described in
// docs/camera.md): root <characteristicsCameraCMS>, <manufacturerSN>, <siliosSN>, <reference>,
// <filterCentering> and <filterFWHM> (per sensor channel, in nm, separated by '-'), and
// <crosstalkCorrectionCoefficients> (C*C values, row by row, separated by '*'). The mosaic layout and
// sensor size are not in the readable part of the vendor's files (its description file is
// encrypted), so they come from one of our calibration files. Host-side only (libxml2 is shared).
#pragma once

#include <string>
#include <vector>

#include "msvs/drivers/toucan.hpp"

namespace msvs {

struct SiliosCharacteristics {
  std::string manufacturer_sn, silios_sn, reference;
  std::vector<double> centre_nm, fwhm_nm;  // per sensor channel
  std::vector<double> crosstalk;           // channels^2, row-major; empty when the file has none
};

// `origin` (the file name) names errors.
Result<SiliosCharacteristics> parse_silios_characteristics(const std::string& xml, const std::string& origin);
Result<SiliosCharacteristics> load_silios_characteristics(const std::string& path);
// The unit's own bands and crosstalk on the sensor size and mosaic of `layout`; validated as a
// calibration file would be (the result formats and parses back through parse_toucan_calibration).
Result<ToucanCalibration> calibration_from_silios(const SiliosCharacteristics& unit, const ToucanCalibration& layout,
                                                  const std::string& origin);

}  // namespace msvs
