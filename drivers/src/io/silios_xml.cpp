// SILIOS characteristics import through libxml2 (see the header).
#include "msvs/drivers/silios_xml.hpp"

#include <libxml/parser.h>
#include <libxml/tree.h>

#include <cstdlib>
#include <fstream>
#include <memory>
#include <sstream>

namespace msvs {
namespace {

Error xml_error(const std::string& origin, const std::string& what) { return bad_input(origin + ": " + what); }

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r\n") - a + 1);
}

// "430-470-520" or "0.99*-0.09*..." -> numbers; every field must be a whole number. A '-' right after
// the separator or at the start is a sign, which is why the list is split on the separator only.
Result<std::vector<double>> split_numbers(const std::string& text, char sep, const std::string& origin,
                                          const std::string& tag) {
  std::vector<double> v;
  std::size_t start = 0;
  const std::string t = trim(text);
  if (t.empty()) return xml_error(origin, "<" + tag + "> is empty");
  while (start <= t.size()) {
    std::size_t end = t.find(sep, sep == '-' ? start + 1 : start);
    if (end == std::string::npos) end = t.size();
    const std::string field = trim(t.substr(start, end - start));
    char* stop = nullptr;
    const double x = std::strtod(field.c_str(), &stop);
    if (field.empty() || stop != field.c_str() + field.size())
      return xml_error(origin,
                       "<" + tag + "> value " + std::to_string(v.size() + 1) + " '" + field + "' is not a number");
    v.push_back(x);
    start = end + 1;
  }
  return v;
}

}  // namespace

Result<SiliosCharacteristics> parse_silios_characteristics(const std::string& xml, const std::string& origin) {
  std::unique_ptr<xmlDoc, void (*)(xmlDocPtr)> doc(
      xmlReadMemory(xml.data(), static_cast<int>(xml.size()), origin.c_str(), nullptr,
                    XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING),
      xmlFreeDoc);
  if (!doc) {
    const xmlError* e = xmlGetLastError();
    return xml_error(origin, e != nullptr ? "not well-formed XML (line " + std::to_string(e->line) + ": " +
                                                trim(e->message != nullptr ? e->message : "") + ")"
                                          : "not well-formed XML");
  }
  const xmlNode* root = xmlDocGetRootElement(doc.get());
  if (root == nullptr || xmlStrcmp(root->name, reinterpret_cast<const xmlChar*>("characteristicsCameraCMS")) != 0)
    return xml_error(origin, "the root element is not <characteristicsCameraCMS> (not a SILIOS characteristics file)");
  auto text_of = [&](const char* tag) -> std::string {
    for (const xmlNode* n = root->children; n != nullptr; n = n->next)
      if (n->type == XML_ELEMENT_NODE && xmlStrcmp(n->name, reinterpret_cast<const xmlChar*>(tag)) == 0) {
        xmlChar* c = xmlNodeGetContent(n);
        std::string s = c != nullptr ? reinterpret_cast<const char*>(c) : "";
        xmlFree(c);
        return trim(s);
      }
    return "\x01";  // absent (distinct from an empty element)
  };
  SiliosCharacteristics u;
  u.manufacturer_sn = text_of("manufacturerSN");
  u.silios_sn = text_of("siliosSN");
  u.reference = text_of("reference");
  if (u.silios_sn == "\x01" || u.silios_sn.empty())
    return xml_error(origin, "<siliosSN> (the unit's serial number) is missing");
  for (std::string* s : {&u.manufacturer_sn, &u.reference})
    if (*s == "\x01") s->clear();
  for (const auto& [tag, out] : {std::pair<const char*, std::vector<double>*>{"filterCentering", &u.centre_nm},
                                 std::pair<const char*, std::vector<double>*>{"filterFWHM", &u.fwhm_nm}}) {
    const std::string t = text_of(tag);
    if (t == "\x01") return xml_error(origin, std::string("<") + tag + "> is missing");
    auto v = split_numbers(t, '-', origin, tag);
    if (!v) return v.error();
    *out = std::move(v.value());
  }
  if (u.centre_nm.size() != u.fwhm_nm.size())
    return xml_error(origin, "<filterCentering> has " + std::to_string(u.centre_nm.size()) + " bands, <filterFWHM> " +
                                 std::to_string(u.fwhm_nm.size()));
  const std::string x = text_of("crosstalkCorrectionCoefficients");
  if (x != "\x01") {
    auto v = split_numbers(x, '*', origin, "crosstalkCorrectionCoefficients");
    if (!v) return v.error();
    if (v->size() != u.centre_nm.size() * u.centre_nm.size())
      return xml_error(origin, "<crosstalkCorrectionCoefficients> has " + std::to_string(v->size()) + " values, a " +
                                   std::to_string(u.centre_nm.size()) + "x" + std::to_string(u.centre_nm.size()) +
                                   " matrix needs " + std::to_string(u.centre_nm.size() * u.centre_nm.size()));
    u.crosstalk = std::move(v.value());
  }
  return u;
}

Result<SiliosCharacteristics> load_silios_characteristics(const std::string& path) {
  std::ifstream f(path);
  if (!f) return bad_input("cannot read SILIOS characteristics file '" + path + "'");
  std::stringstream ss;
  ss << f.rdbuf();
  return parse_silios_characteristics(ss.str(), path);
}

Result<ToucanCalibration> calibration_from_silios(const SiliosCharacteristics& unit, const ToucanCalibration& layout,
                                                  const std::string& origin) {
  if (static_cast<int>(unit.centre_nm.size()) != layout.channels)
    return xml_error(origin, "the unit has " + std::to_string(unit.centre_nm.size()) + " bands, the layout's mosaic " +
                                 std::to_string(layout.channels));
  ToucanCalibration cal = layout;
  cal.unit = unit.silios_sn + (unit.manufacturer_sn.empty() ? "" : " (body " + unit.manufacturer_sn + ")");
  cal.bands.clear();
  for (std::size_t i = 0; i < unit.centre_nm.size(); ++i) cal.bands.push_back({unit.centre_nm[i], unit.fwhm_nm[i]});
  cal.crosstalk = unit.crosstalk;
  cal.dark = Cube{};
  cal.flat = Cube{};
  // Through our own parser: the same validation (plausible bands, non-singular crosstalk) and the
  // wavelength order.
  return parse_toucan_calibration(format_toucan_calibration(cal), origin + " (imported)");
}

}  // namespace msvs
