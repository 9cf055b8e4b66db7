// Passes over all grains (or the rows of their list) split between threads, each over one
// contiguous run: the simulation's threads own such runs, so each thread reads mostly lines
// already in its own cache. Used by the neighbour list's build and the springs' carry across it.
#pragma once

#include <algorithm>
#include <cstddef>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace dem {

// How many runs a pass over n grains takes on `threads` threads: one a thread, none shorter
// than 2,048 grains (below that a fork costs more than the pass).
inline unsigned grain_runs(unsigned threads, std::size_t n) {
  return static_cast<unsigned>(std::clamp<std::size_t>(threads, 1, std::max<std::size_t>(n / 2048, 1)));
}

// body(t, from, to) for each run t of [0, n) (runs from grain_runs), in parallel when more than one.
template <typename Body>
void over_grain_runs(unsigned runs, std::size_t n, Body&& body) {
#ifdef _OPENMP
  if (runs > 1) {
#pragma omp parallel num_threads(runs)
    {
      const auto t = static_cast<unsigned>(omp_get_thread_num());
      body(t, n * t / runs, n * (t + 1) / runs);
    }
    return;
  }
#endif
  for (unsigned t = 0; t < runs; ++t) body(t, n * t / runs, n * (t + 1) / runs);
}

}  // namespace dem
