// Helpers shared by the files of dem_case; not part of its interface.
#pragma once

#include <string>

namespace dem::service {

// Shortest text that reads back as the same double ("0.1", "1e-5", "nan"); with `significant`
// > 0, of x rounded to that many significant digits (for values the code derived).
std::string format_number(double x, int significant = 0);

}  // namespace dem::service
