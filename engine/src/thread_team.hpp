// The engine's parallel regions need teams of exactly the threads asked for: each thread takes
// its part of the work by its number (the list's scan, the passes over grains, the force rows
// and kicks), and in the force region threads wait for one another's parts. A smaller team
// would leave parts undone (pairs missing from the list) or wait forever, so every call into
// the engine that forks holds a FullTeams for its span.
#pragma once

#include <string>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace dem {

class FullTeams {
 public:
  // Turns OpenMP's dynamic adjustment of teams off for the calling thread (libgomp's shrinks a
  // team on a loaded machine, by the load average); restored by the destructor. `why_not()`
  // says, naming the setting, why no team of `threads` can be had here, or is empty.
  explicit FullTeams(unsigned threads) {
#ifdef _OPENMP
    if (threads < 2) return;
    const int limit = omp_get_thread_limit();
    if (static_cast<long long>(threads) > limit) {
      why_not_ = "run.threads = " + std::to_string(threads) + ", but OpenMP allows this process at most " +
                 std::to_string(limit) + " thread(s) (OMP_THREAD_LIMIT): ask for at most that many";
      return;
    }
    if (omp_get_active_level() >= omp_get_max_active_levels()) {
      why_not_ = "run.threads = " + std::to_string(threads) +
                 ", but the engine was called inside a parallel region where OpenMP nests no further "
                 "(OMP_MAX_ACTIVE_LEVELS): ask for one thread, or allow another level";
      return;
    }
    dynamic_was_ = omp_get_dynamic() != 0;
    if (dynamic_was_) omp_set_dynamic(0);
#else
    (void)threads;
#endif
  }
  ~FullTeams() {
#ifdef _OPENMP
    if (dynamic_was_) omp_set_dynamic(1);
#endif
  }
  FullTeams(const FullTeams&) = delete;
  FullTeams& operator=(const FullTeams&) = delete;

  const std::string& why_not() const { return why_not_; }

 private:
  std::string why_not_;
  bool dynamic_was_ = false;
};

}  // namespace dem
