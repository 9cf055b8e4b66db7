// A grain thrown far above the bed (the open top: dilute, agitated regimes send grains tens of
// D up). The neighbour list keeps only occupied cells (engine/src/neighbor_list.hpp), so
// neither its memory nor the cost of a step may grow with the height the grain reaches.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <ctime>

#include "stress_util.hpp"

namespace dem::stress {
namespace {

double thread_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
}

long peak_rss_kib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

// At each sample: the height of the escaping grain, the state's bytes, the CPU time so far.
struct Watch : Observer {
  std::size_t grain = 0;
  std::vector<double> z, cpu;
  std::vector<std::uint64_t> steps, rebuilds;
  std::vector<std::size_t> bytes;
  void on_sample(const Simulation& sim, const Sample& s) override {
    z.push_back(sim.grains().z[sim.place_of(static_cast<std::uint32_t>(grain))]);
    cpu.push_back(thread_cpu_seconds());
    steps.push_back(s.step);
    rebuilds.push_back(sim.neighbor_rebuilds());
    bytes.push_back(sim.state_bytes());
  }
};

// A bed of 128 grains (study materials, theta = 0) and one grain thrown up from its top at
// 40 sqrt(gD): it is 150 D up after 4 time units (40 t - t^2/2) and still rising (apex 800 D).
// Checks: the run ends normally; state_bytes() at the end is within 1 % of its value at the
// start (it holds capacities: no growth with height); the peak RSS grows by less than 4 MiB
// over the run; the CPU time per step while the grain is above 100 D is at most 3 times that
// while it is below 30 D (both windows rebuild the list every ~25 steps, as the fast grain
// moves 0.004 D a step against a half skin of 0.1 D). The bound is loose for a busy machine;
// a cell grid spanning the heights would cost 5 times more per rebuild, or run out of memory.
TEST(Escape, GrainFarAboveTheBedCostsNoMemoryNorTime) {
  test::Bed bed = test::fcc_bed(4, 4, 2, 1e-3, 9);
  double top = 0;
  for (const GrainInit& g : bed.grains) top = std::max(top, g.position.z() + 0.5);
  bed.grains.push_back(test::grain(Vec3(2.1, 3.1, top + 1), Vec3(0, 0, 40)));
  dem::v1::Case c = channel_case(bed.length, bed.width, 0, bed.grains);
  c.mutable_run()->set_dt(1e-4);
  c.mutable_run()->set_duration(4);
  c.mutable_run()->set_sample_interval(0.05);
  Simulation sim(dem::service::scene_from_case(c));
  Watch w;
  w.grain = bed.grains.size() - 1;
  Observer* obs[] = {&w};
  const long rss0 = peak_rss_kib();
  const RunOutcome o = sim.run(obs);
  const long rss1 = peak_rss_kib();
  ASSERT_EQ(o.end, RunEnd::kDuration) << o.message;
  // CPU time per step below 30 D and above 100 D: the median over the sampling intervals of
  // each window, so that a burst of load on a shared machine during one window (it happened
  // in CI: 1.56x from the totals, 1.04-1.09x in runs on their own) does not decide it.
  std::vector<double> low_rates, high_rates;
  std::uint64_t low_steps = 0, high_steps = 0, low_rebuilds = 0, high_rebuilds = 0;
  for (std::size_t k = 1; k < w.z.size(); ++k) {
    const double dcpu = w.cpu[k] - w.cpu[k - 1];
    const std::uint64_t dsteps = w.steps[k] - w.steps[k - 1];
    const std::uint64_t drebuilds = w.rebuilds[k] - w.rebuilds[k - 1];
    if (dsteps == 0) continue;
    if (w.z[k] < 30) low_rates.push_back(dcpu / dsteps), low_steps += dsteps, low_rebuilds += drebuilds;
    if (w.z[k - 1] > 100) high_rates.push_back(dcpu / dsteps), high_steps += dsteps, high_rebuilds += drebuilds;
  }
  ASSERT_GT(low_rates.size(), 4u);
  ASSERT_GT(high_rates.size(), 4u);
  auto median = [](std::vector<double> v) {
    std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
    return v[v.size() / 2];
  };
  const double low = median(low_rates), high = median(high_rates);
  report("escape_final_height", w.z.back());
  report("escape_state_bytes_start", static_cast<double>(w.bytes.front()));
  report("escape_state_bytes_end", static_cast<double>(w.bytes.back()));
  report("escape_state_bytes_max", static_cast<double>(*std::max_element(w.bytes.begin(), w.bytes.end())));
  report("escape_peak_rss_growth_kib", static_cast<double>(rss1 - rss0));
  report("escape_cpu_per_step_below_30D", low);
  report("escape_cpu_per_step_above_100D", high);
  report("escape_steps_per_rebuild_below_30D", static_cast<double>(low_steps) / low_rebuilds);
  report("escape_steps_per_rebuild_above_100D", static_cast<double>(high_steps) / high_rebuilds);
  EXPECT_GT(w.z.back(), 140);
  const std::size_t max_bytes = *std::max_element(w.bytes.begin(), w.bytes.end());
  EXPECT_LE(max_bytes, w.bytes.front() + w.bytes.front() / 100);
  EXPECT_LT(rss1 - rss0, 4096);
  // A gross bound: timing on a shared machine moves by 1.5x between runs (medians of 0.75x to
  // 1.46x were seen with the same binary); the failure guarded against costs 5x.
  EXPECT_LT(high, 3 * low);
}

}  // namespace
}  // namespace dem::stress
