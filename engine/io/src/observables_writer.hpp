// Groups of the study's observables in the result file: /profiles, /maps, /summary, and the
// grain snapshots /snapshots (docs/result-file.md). Internal to engine/io.
#pragma once

#include <H5Cpp.h>

#include "dem/observables/flow_observer.hpp"

namespace dem {
class Simulation;
}

namespace dem::io {

// Writes (replacing) /profiles, /maps and /summary from a summary of the run.
void write_observables(H5::H5File& file, const observables::FlowSummary& summary);

// Writes /snapshots/step_<step> (N x 10, the columns of /grains) with attributes time, step.
void write_snapshot(H5::H5File& file, const Simulation& sim);

}  // namespace dem::io
