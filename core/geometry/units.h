// Units of a target mesh file: OBJ carries none, and DCCs default to
// centimetres (Maya), metres (Blender, glTF), inches, or their own
// (MakeHuman: decimetres). Millimetres per unit.
#ifndef NFDT_CORE_GEOMETRY_UNITS_H_
#define NFDT_CORE_GEOMETRY_UNITS_H_

#include <string>

#include "absl/status/statusor.h"

namespace nfdt {

inline constexpr double kMillimetre = 1.0;
inline constexpr double kCentimetre = 10.0;
inline constexpr double kInch = 25.4;
inline constexpr double kDecimetre = 100.0;
inline constexpr double kMetre = 1000.0;

// "mm", "cm", "dm", "in", "m" -> millimetres per unit; "auto" -> 0
// (detected). INVALID_ARGUMENT naming the accepted spellings otherwise.
absl::StatusOr<double> ParseUnits(const std::string& name);
// The inverse for reports: "mm", "cm", "dm", "in", "m" or "x<factor> mm".
std::string UnitsName(double unit_mm);

}  // namespace nfdt

#endif  // NFDT_CORE_GEOMETRY_UNITS_H_
