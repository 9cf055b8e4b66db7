// The stationary-window fields a result file keeps (/profiles and /maps, docs/result-file.md),
// read back so that the quantities derived from them (phi_max, the regime and what it is read
// from) can be computed again after the run, e.g. when the analysis has changed since.
#pragma once

#include <string>

#include "dem/observables/profiles.hpp"

namespace dem::io {

struct WindowFields {
  observables::HeightProfiles profiles;  // centre and full width
  observables::CrossSectionMaps maps;
};

// Throws ResultFileError (result_writer.hpp) naming the file and the group or dataset that is
// missing or malformed (a run that ended before writing its observables has none).
WindowFields read_window_fields(const std::string& path);

}  // namespace dem::io
