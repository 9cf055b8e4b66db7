#pragma once

#include <vector>

#include "dem/scene.hpp"

namespace dem {

// Random, non-overlapping grains at rest in a loose layer above the base (random sequential
// addition), reproducible from scene.seed. Throws std::runtime_error if the layer cannot hold
// them at the requested packing fraction.
std::vector<GrainInit> random_loose_packing(const Scene& scene);

}  // namespace dem
