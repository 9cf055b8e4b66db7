// Helpers shared by the files of dem_case; not part of its interface.
#pragma once

#include <string>

namespace dem::service {

// Shortest text that reads back as the same double ("0.1", "1e-05", "nan").
std::string format_number(double x);

}  // namespace dem::service
