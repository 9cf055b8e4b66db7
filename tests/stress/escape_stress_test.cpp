// A grain thrown far above the bed (the open top: dilute, agitated regimes send grains tens of
// D up). The neighbour list keeps only occupied cells (engine/src/neighbor_list.hpp), so
// neither its memory nor the work of a build may grow with the height the grain reaches. The
// work is counted (Simulation::neighbor_build_work: layers and cell slots the build visited),
// not timed: a count is the same on a loaded machine, and a unit test has no clock to trust.
#include <gtest/gtest.h>
#include <sys/resource.h>

#include <algorithm>
#include <memory>

#include "stress_util.hpp"

namespace dem::stress {
namespace {

long peak_rss_kib() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_maxrss;
}

// At each sample: the height of the escaping grain, the state's bytes, the last build's work.
struct Watch : Observer {
  std::size_t grain = 0;
  std::vector<double> z;
  std::vector<std::uint64_t> steps, rebuilds;
  std::vector<std::size_t> bytes;
  std::vector<NeighborBuildWork> work;
  void on_sample(const Simulation& sim, const Sample& s) override {
    z.push_back(sim.grains().z[sim.place_of(static_cast<std::uint32_t>(grain))]);
    steps.push_back(s.step);
    rebuilds.push_back(sim.neighbor_rebuilds());
    bytes.push_back(sim.state_bytes());
    work.push_back(sim.neighbor_build_work());
  }
};

// A bed of 128 grains (study materials, theta = 0) on top of which a grain is put.
test::Bed bed_with_grain_above(const Vec3& position, const Vec3& velocity) {
  test::Bed bed = test::fcc_bed(4, 4, 2, 1e-3, 9);
  bed.grains.push_back(test::grain(position, velocity));
  return bed;
}
double top_of(const test::Bed& bed) {
  double top = 0;
  for (const GrainInit& g : bed.grains) top = std::max(top, g.position.z() + 0.5);
  return top;
}

// The bed and one grain thrown up from its top at 40 sqrt(gD): it is 150 D up after 4 time
// units (40 t - t^2/2) and still rising (apex 800 D). Checks: the run ends normally;
// state_bytes() at the end is within 1 % of its value at the start (it holds capacities: no
// growth with height); the peak RSS grows by less than 4 MiB over the run; the builds seen at
// the samples while the grain is above 100 D visit no more layers or cells than the most seen
// below 30 D, plus 2 % (room for the bed's grains to jitter across cell boundaries). A scan
// stepping through the empty layers up to the grain visits 5 times as many layers at 150 D as
// below 30 D, grids spanning the heights 3 times as many cells. Both windows rebuild the list
// every ~25 steps, as the fast grain moves 0.004 D a step against a half skin of 0.1 D.
TEST(Escape, GrainFarAboveTheBedCostsNoMemoryNorWork) {
  const double top = top_of(test::fcc_bed(4, 4, 2, 1e-3, 9));
  test::Bed bed = bed_with_grain_above(Vec3(2.1, 3.1, top + 1), Vec3(0, 0, 40));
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
  NeighborBuildWork low, high;  // the most of any build in each window
  auto most = [](NeighborBuildWork& into, const NeighborBuildWork& w) {
    into.layers = std::max(into.layers, w.layers);
    into.cells = std::max(into.cells, w.cells);
  };
  std::size_t low_samples = 0, high_samples = 0;
  std::uint64_t low_steps = 0, high_steps = 0, low_rebuilds = 0, high_rebuilds = 0;
  for (std::size_t k = 1; k < w.z.size(); ++k) {
    const std::uint64_t dsteps = w.steps[k] - w.steps[k - 1];
    const std::uint64_t drebuilds = w.rebuilds[k] - w.rebuilds[k - 1];
    if (w.z[k] < 30) {
      most(low, w.work[k]);
      ++low_samples, low_steps += dsteps, low_rebuilds += drebuilds;
    }
    if (w.z[k - 1] > 100) {
      most(high, w.work[k]);
      ++high_samples, high_steps += dsteps, high_rebuilds += drebuilds;
    }
  }
  ASSERT_GT(low_samples, 4u);
  ASSERT_GT(high_samples, 4u);
  report("escape_final_height", w.z.back());
  report("escape_state_bytes_start", static_cast<double>(w.bytes.front()));
  report("escape_state_bytes_end", static_cast<double>(w.bytes.back()));
  const std::size_t max_bytes = *std::max_element(w.bytes.begin(), w.bytes.end());
  report("escape_state_bytes_max", static_cast<double>(max_bytes));
  report("escape_peak_rss_growth_kib", static_cast<double>(rss1 - rss0));
  report("escape_build_layers_below_30D", static_cast<double>(low.layers));
  report("escape_build_layers_above_100D", static_cast<double>(high.layers));
  report("escape_build_cells_below_30D", static_cast<double>(low.cells));
  report("escape_build_cells_above_100D", static_cast<double>(high.cells));
  report("escape_steps_per_rebuild_below_30D", static_cast<double>(low_steps) / low_rebuilds);
  report("escape_steps_per_rebuild_above_100D", static_cast<double>(high_steps) / high_rebuilds);
  EXPECT_GT(w.z.back(), 140);
  EXPECT_LE(max_bytes, w.bytes.front() + w.bytes.front() / 100);
  EXPECT_LT(rss1 - rss0, 4096);
  EXPECT_GT(low_rebuilds, 0u);
  EXPECT_GT(high_rebuilds, 0u);
  EXPECT_LE(high.layers, low.layers + low.layers / 50);
  EXPECT_LE(high.cells, low.cells + low.cells / 50);
}

// The same bed at rest with a grain at rest 1e3 D or 1e6 D above it (a height no flow reaches):
// the list's build visits the same layers and cells, and the state holds the same bytes, at
// both heights; the grain adds one layer, its own, to those of the bed alone; the three
// simulations raise the peak RSS by less than 4 MiB (grids spanning the heights took 127 MiB).
TEST(Escape, AGrainAMillionDiametersUpCostsWhatOneAThousandUpDoes) {
  const test::Bed alone = test::fcc_bed(4, 4, 2, 1e-3, 9);
  const double top = top_of(alone);
  auto built = [&](const std::vector<GrainInit>& grains) {
    dem::v1::Case c = channel_case(alone.length, alone.width, 0, grains);
    c.mutable_run()->set_dt(1e-4);
    return std::make_unique<Simulation>(dem::service::scene_from_case(c));  // its first build
  };
  const long rss0 = peak_rss_kib();
  const auto bed = built(alone.grains);
  const auto thousand = built(bed_with_grain_above(Vec3(2.1, 3.1, top + 1e3), Vec3::Zero()).grains);
  const auto million = built(bed_with_grain_above(Vec3(2.1, 3.1, top + 1e6), Vec3::Zero()).grains);
  const long rss1 = peak_rss_kib();
  const NeighborBuildWork w0 = bed->neighbor_build_work(), w3 = thousand->neighbor_build_work(),
                          w6 = million->neighbor_build_work();
  report("escape_build_layers_bed", static_cast<double>(w0.layers));
  report("escape_build_layers_1e6D", static_cast<double>(w6.layers));
  report("escape_build_cells_bed", static_cast<double>(w0.cells));
  report("escape_build_cells_1e6D", static_cast<double>(w6.cells));
  report("escape_state_bytes_1e6D", static_cast<double>(million->state_bytes()));
  report("escape_peak_rss_growth_1e6D_kib", static_cast<double>(rss1 - rss0));
  ASSERT_EQ(million->grains().z.size(), alone.grains.size() + 1);
  EXPECT_GT(w0.layers, 0u);
  EXPECT_EQ(w3.layers, w0.layers + 1);
  EXPECT_EQ(w6.layers, w3.layers);
  EXPECT_EQ(w6.cells, w3.cells);
  EXPECT_GT(w3.cells, w0.cells);
  EXPECT_EQ(million->state_bytes(), thousand->state_bytes());
  EXPECT_LT(rss1 - rss0, 4096);
}

}  // namespace
}  // namespace dem::stress
