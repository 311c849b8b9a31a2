#include "core/geometry/units.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace nfdt {

absl::StatusOr<double> ParseUnits(const std::string& name) {
  if (name == "auto") return 0.0;
  if (name == "mm") return kMillimetre;
  if (name == "cm") return kCentimetre;
  if (name == "dm") return kDecimetre;
  if (name == "in") return kInch;
  if (name == "m") return kMetre;
  return absl::InvalidArgumentError(absl::StrCat(
      "units \"", name, "\": expected one of auto, mm, cm, dm, in, m"));
}

std::string UnitsName(double unit_mm) {
  if (unit_mm == kMillimetre) return "mm";
  if (unit_mm == kCentimetre) return "cm";
  if (unit_mm == kDecimetre) return "dm";
  if (unit_mm == kInch) return "in";
  if (unit_mm == kMetre) return "m";
  return absl::StrFormat("x%g mm", unit_mm);
}

}  // namespace nfdt
