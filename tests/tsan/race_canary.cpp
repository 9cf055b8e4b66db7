// A data race on purpose: scripts/tsan.sh builds this with the engine's sanitizer flags and
// requires ThreadSanitizer to report it, so a clean report on the engine means the harness
// (TSan + Archer for OpenMP) was looking, not that it was blind.
#include <cstdio>

int main() {
  double sum = 0;
#pragma omp parallel num_threads(2)
  for (int k = 0; k < 100000; ++k) sum += 1.0;  // unsynchronised read-modify-write
  std::printf("%g\n", sum);
  return 0;
}
