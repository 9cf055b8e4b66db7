#include "dem/simulation.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cstring>
#include <exception>
#include <limits>
#include <memory>
#include <numeric>
#include <cmath>
#include <span>
#include <sstream>
#include <type_traits>
#include <utility>

#ifdef _OPENMP
#include <omp.h>
#endif

#include "dem/contact_law.hpp"
#include "find_contacts.hpp"
#include "grain_runs.hpp"
#include "initial_packing.hpp"
#include "lanes.hpp"
#include "neighbor_list.hpp"
#include "periodic.hpp"
#include "thread_team.hpp"
#include "transpose.hpp"

namespace dem {

namespace {

// The walls of the channel, each a plane with the unit normal pointing into the channel.
enum Wall : int { kBase = 0, kLeft = 1, kRight = 2, kWallCount = 3 };

// The first outcome an observer asks for (Observer::requested_end), if any.
std::optional<RunOutcome> requested_end(std::span<Observer* const> observers) {
  for (const Observer* o : observers)
    if (std::optional<RunOutcome> end = o->requested_end()) return end;
  return std::nullopt;
}

std::string describe(std::uint64_t step, double time) {
  std::ostringstream s;
  s << "step " << step << ", t = " << time;
  return s.str();
}

// Waits until `flag` holds `value` (an evaluation or a pass another thread publishes with a
// release store). Spins first, as libgomp's barriers do by default: on these VMs a futex wake
// costs the waking thread about 20 us (measured: the second thread's walls took 0.13 s instead
// of 0.035 over 5,000 steps while it woke the other at every step); then sleeps
// (std::atomic::wait), so that more threads than CPUs do not spin each other out.
void wait_for(const std::atomic<std::uint64_t>& flag, std::uint64_t value) {
  constexpr int kSpins = 1 << 16;  // a few hundred microseconds
  for (int spin = 0; spin < kSpins; ++spin) {
    if (flag.load(std::memory_order_acquire) == value) return;
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
  for (std::uint64_t seen = flag.load(std::memory_order_acquire); seen != value;
       seen = flag.load(std::memory_order_acquire))
    flag.wait(seen, std::memory_order_acquire);
}

// Velocity-Verlet integrates a linear contact stably only for dt < 2/omega, omega the highest
// frequency of the contact: sqrt(k_n/m_eff) normally, sqrt(k_t/((2/7) m_eff)) tangentially for
// a sticking spring with history. Beyond it, a contact's outcome is meaningless (a head-on
// restitution of 0.97 comes out anywhere between 0.07 and 35) without anything non-finite.
double stability_limit(const MaterialPair& pair, double effective_mass) {
  const PairCoefficients c = pair.resolve(effective_mass);
  double limit = c.k_n > 0 ? 2 * std::sqrt(effective_mass / c.k_n) : HUGE_VAL;
  if (c.k_t > 0 && c.mu > 0 && pair.tangential == TangentialLaw::kHistory)
    limit = std::min(limit, 2 * std::sqrt((2.0 / 7.0) * effective_mass / c.k_t));
  return limit;
}

}  // namespace

// Two and four doubles as one value (GCC and clang vector extensions), where a loop over a few
// values must be vector operations and the compiler does not make it so.
typedef double Lanes2 __attribute__((vector_size(16)));
typedef double Lanes4 __attribute__((vector_size(32)));

// What the force evaluation leaves per grain for the kicks, interleaved (Impl::loads), kStride
// values per grain: the force (mg); with the energy audit (Scene::energy_audit) the dissipative
// part of the normal contact forces and the tangential contact forces (mg), whose works in the
// kicks are the audit's measure of the losses (see step()); then the torque (mgD). Frictionless
// scenes leave the torque (and the tangential forces) at zero: a contact adds kFrictionless.
// Without the audit a contact adds half as much to each grain, and the kicks read half as much.
template <bool kAudit>
struct LoadLayout {
  static constexpr int kFx = 0, kFy = 1, kFz = 2;
  static constexpr int kDnx = 3, kDny = 4, kDnz = 5, kFtx = 6, kFty = 7, kFtz = 8;  // audit only
  static constexpr int kTx = kAudit ? 9 : 3, kTy = kTx + 1, kTz = kTx + 2;
  static constexpr int kStride = kAudit ? 12 : 6;
  static constexpr int kFrictionless = kAudit ? 6 : 3;
};
constexpr int load_stride(bool audit) { return audit ? LoadLayout<true>::kStride : LoadLayout<false>::kStride; }
// Where a force evaluation starts a grain's sums: its weight (mg), zeros after it.
template <bool kAudit>
inline void start_loads(double* row, double mass, const Vec3& gravity) {
  using L = LoadLayout<kAudit>;
  for (int c = 0; c < L::kStride; ++c) row[c] = 0.0;
  row[L::kFx] = mass * gravity.x();
  row[L::kFy] = mass * gravity.y();
  row[L::kFz] = mass * gravity.z();
}

struct Simulation::Impl {
  explicit Impl(const Scene& scene)
      : neighbors(scene.length, scene.width, scene.neighbor_skin, thread_count(scene)) {
    threads = thread_count(scene);
    stride = load_stride(scene.energy_audit);
    if (threads > 1) thread_shares = scene.thread_shares;
  }
  static unsigned thread_count(const Scene& scene) {
#ifdef _OPENMP
    return std::max(1u, scene.threads);
#else
    return 1;
#endif
  }

  NeighborList neighbors;
  // Tangential springs of grain/grain contacts, aligned with neighbors.partners(), D.
  PageIsolatedVector<double> spring_x, spring_y, spring_z;
  // Per pair: 1 if its spring may be non-zero (the pair was in contact at the last evaluation,
  // or the list was just built). The force loop zeroes the spring of a pair found open only
  // then, instead of rewriting every open pair's spring at every step.
  PageIsolatedVector<std::uint8_t> spring_held;
  void hold_all_springs() { spring_held.assign(spring_x.size(), 1); }
  // Tangential springs of grain/wall contacts, kWallCount per grain.
  PageIsolatedVector<Vec3> wall_springs;
  // The start state's index of the grain at each place in memory (Scene::sort_interval): what
  // outputs and messages call the grain; places is its inverse.
  std::vector<std::uint32_t> ids, places;
  void index_places() {
    places.resize(ids.size());
    for (std::size_t k = 0; k < ids.size(); ++k) places[ids[k]] = static_cast<std::uint32_t>(k);
  }

  // Coefficients resolved once when all grains have the same mass and radius.
  bool monodisperse = true;
  PairCoefficients grain_grain, grain_wall;

  // Per grain, from the last force evaluation (LoadLayout): the force and torque and, with the
  // energy audit, the dissipative part of the normal contact forces (damping, clip) and the
  // tangential contact forces, whose work in the kicks the audit measures (see step()).
  // Interleaved, `stride` per grain: what a contact adds to both its grains lies together, in
  // one or two cache lines, and the pair loop's additions to grain j cost a few vector operations.
  PageIsolatedVector<double> loads;
  int stride = LoadLayout<true>::kStride;
  // The loads hold each grain's weight (and zeros), the start of the next evaluation's sums:
  // a kick pass that drifts (every pass but a step() call's last) writes them back as soon as
  // it has read a block's forces, while its rows are in the caches, instead of the
  // evaluation's own pass over them. Cleared by whatever else writes or moves the loads (an evaluation, a reordering of the
  // grains, a checkpoint's restore).
  bool loads_are_weights = false;
  // Per group of eight grains (the kick's vector of grains; threads' ranges are whole groups),
  // when the evaluation marks them (mark_touched): 0 when it added nothing to the group's
  // loads, which then hold exactly the weights it started from. The kicks after it take an
  // unmarked group's weights without loading them, and leave its loads as they are. Most of a
  // dilute flow's grains touch nothing: its kicks read and rewrote 192 bytes a grain for
  // weights they knew. 16-bit flags, not bytes: a byte store may alias anything, and the force
  // loop would reload what it holds in registers after each one.
  PageIsolatedVector<std::uint16_t> group_touched;
  // Whether the last evaluation marked the groups, and whether the next will: only when its
  // contacts are few (fewer than a quarter of the grains'; a dense bed touches every group).
  // The evaluations and kicks that mark or read the marks are copies of their own, so a dense
  // bed runs none of their code (docs/performance.md, twenty-first session). From the contacts
  // alone: the same choice on every run, and either way the same bits.
  bool mark_touched = false, mark_touched_next = false;
  double spring_energy = 0;  // (1/2) k_t |xi|^2 over all contacts, at the last evaluation
  // All the tangential losses, measured; dissipated.tangential_damping sums the contacts'
  // estimates of the damping part, and sliding is the rest.
  double tangential_losses = 0;
  void add_tangential_loss(double loss) { tangential_losses += loss; }

  // Energy audit accumulators, mgD.
  double gravity_work = 0;
  double elastic = 0;
  ContactDissipation dissipated;
  double initial_mechanical = 0;  // kinetic + elastic at t = 0
  // Whatever here outlives a step must be saved by checkpoint() and put back by restore()
  // (end of this file), or a resumed run is no longer bitwise identical.
  std::size_t contacts = 0;

  // The step the neighbour list was last built at (its age sets the next skin).
  std::uint64_t built_at_step = 0;

  // Stability limits of dt for the lightest grains' contacts (stability_limit), sqrt(D/g).
  double dt_limit_grain = HUGE_VAL, dt_limit_wall = HUGE_VAL;

  // The deepest overlap of the last force evaluation, as a fraction of the pair's mean diameter.
  double deepest_overlap = 0;
  std::uint32_t deepest_i = 0, deepest_j = 0;  // j == UINT32_MAX - wall for a wall

  // Threads of the force loop (OpenMP). The rows of the half neighbour list are cut into parts
  // (Impl::partition: at each rebuild, by pair count, on the kicks' 64-grain blocks), and
  // thread t does the parts [thread_parts[t], thread_parts[t + 1]): the rows [rows[t],
  // rows[t + 1]) and the grains of that range. A part writes its grains' sums in place and what
  // its pairs give to grains beyond it (j > i) into its own spill, which the grains' part adds
  // after its walls, in part order, whichever thread did either part. So each grain's sum is
  // made the same way whatever the parts' threads: the split between threads may follow their
  // measured speeds (Impl::balance) and the results are still the same run to run for a given
  // thread count, without atomics on the sums. The parts lie around the even cuts, a few
  // each side (kPartsEachSide, kPartStep): far from them a thread's rows are one part.
  struct Spill {
    std::uint32_t begin = 0, size = 0;  // grains [begin, end())
    std::uint32_t end() const { return begin + size; }
    PageIsolatedVector<double> values;  // stride per grain, as Impl::loads
    // Which grains received something in this evaluation, a bit each: only these are added.
    // The others' values are whatever an earlier evaluation left (a grain's first contact of
    // an evaluation stores over them: add_contact), so the spill needs no clearing, and a
    // dilute flow's, whose 400-odd grains have a few contacts between them, is read only where
    // it holds something (the next thread read it all from the other core's cache).
    std::vector<std::uint64_t> touched;
    void touch(std::uint32_t k) { touched[k >> 6] |= std::uint64_t{1} << (k & 63); }
    bool touched_at(std::uint32_t k) const { return (touched[k >> 6] >> (k & 63)) & 1; }
    template <typename Grain>
    void for_touched(std::uint32_t from, std::uint32_t to, Grain&& grain) const {  // k in [from, to)
      for (std::uint32_t w = from >> 6; w < touched.size() && w * 64 < to; ++w)
        for (std::uint64_t bits = touched[w]; bits; bits &= bits - 1) {
          const std::uint32_t k = w * 64 + static_cast<std::uint32_t>(std::countr_zero(bits));
          if (k >= from && k < to) grain(k);
        }
    }
  };
  struct alignas(64) Sums {  // one cache line each: no false sharing between threads
    double elastic = 0, springs = 0, tangential_damping = 0;
    std::size_t contacts = 0;
    double deepest = 0;
    std::uint32_t deepest_i = 0, deepest_j = 0;
  };
  unsigned threads = 1;
  struct alignas(64) PhaseClock {  // a cache line per thread
    ThreadPhaseTimes times;
    std::chrono::steady_clock::time_point end;  // of the thread's kicks, in the last evaluation
    // Of those kicks, the seconds waited for the sums the thread before carries (step()'s
    // carry_blocks): counted as waiting (wait_end), not kicking.
    double carry_wait = 0;
  };
  std::vector<PhaseClock> phase_clocks;  // per thread (thread_phase_times())
  // The last force evaluation (without barriers, counted from 1) a thread has published
  // something of, on a cache line of its own; the threads that need it wait for it.
  struct alignas(64) Published {
    std::atomic<std::uint64_t> evaluation{0};
  };
  // Per part: the last evaluation whose spilling rows are done (its spill complete), for the
  // threads that add that spill without a barrier between (compute_forces_impl,
  // after_every_thread false).
  std::unique_ptr<Published[]> rows_done;
  // Per thread: the last evaluation it has kicked after, when several run in one parallel
  // region (compute_forces_impl's `next`); and the last whose step thread 0 has ended there
  // (`next` run), which the other threads wait for before the next evaluation or the region's
  // end.
  std::unique_ptr<Published[]> kicked;
  Published stepped;
  std::size_t rows_done_parts = 0;
  std::uint64_t evaluations = 0;  // those without a barrier, counted from 1
  std::vector<std::uint32_t> rows;           // per thread, and n last: rows[t] = part_rows[thread_parts[t]]
  std::vector<std::uint32_t> part_rows;      // per part, and n last: its first row
  std::vector<unsigned> thread_parts;        // per thread, and the part count last: its first part
  std::vector<unsigned> even_cuts;           // per thread: its first part in the even split
  // Per thread t > 0: the cuts (part_rows' indices [first, second)) made around its even cut,
  // where its first part may be: a thread is never left without parts (and so unmeasured).
  std::vector<std::pair<unsigned, unsigned>> cut_range;
  // Per part: its first row with a partner beyond the part (the next part's first row when
  // none). The part's rows from there run first, so that its spill is complete, and the next
  // part's thread may add it and kick, while the rest are done.
  std::vector<std::uint32_t> spill_rows;
  // Per part, and one more past the last: one past the farthest grain the spills of the parts
  // before it reach (0 for the first). A part's rows below it are read by earlier parts, and
  // run last (compute_forces_impl).
  std::vector<std::uint32_t> reach_before;
  std::vector<Spill> spills;
  std::vector<Sums> sums;  // per part
  // Each thread's batch of contacts for the contact law (dem/contact_law.hpp). 256 pairs of
  // the list a block (about 100 contacts on a dense bed): scene a 1.07x without the audit
  // against 64, 1.02x with it; 512 no longer fits the caches (0.88; docs/performance.md).
  using Batch = ContactBatch<256>;
  std::vector<std::unique_ptr<Batch>> batches;
  std::uint64_t partitioned_build = 0;
  static constexpr std::uint32_t kRowBlock = 64;  // grains: the kick pass's block (step())
  // The parts: kPartsEachSide cuts on either side of each even cut (thread t of T at t / T of the
  // pairs), kPartStep / T of the pairs apart: a thread's share can move by up to
  // kPartsEachSide * kPartStep / T of the pairs (0.12 for two threads: speeds 1.6 apart), in
  // steps of kPartStep / T. Each cut adds a spill (a few hundred grains on scene a).
  static constexpr int kPartsEachSide = 2;
  static constexpr double kPartStep = 0.12;
  void partition(std::size_t n, std::span<const std::uint32_t> offsets,
                 std::span<const std::uint32_t> partners) {
    partitioned_build = neighbors.builds();
    const std::uint64_t pairs = offsets[n];
    // On the kicks' blocks: the thread that sums a grain's forces (its row and its walls) kicks
    // it too, and may do so before the other threads are done (compute_forces_impl).
    auto cut_at = [&](double fraction) {
      const auto target = static_cast<std::uint64_t>(std::clamp(fraction, 0.0, 1.0) * static_cast<double>(pairs));
      const auto it = std::lower_bound(offsets.begin(), offsets.begin() + n, target);
      const std::uint32_t row = static_cast<std::uint32_t>(it - offsets.begin());
      return std::min((row + kRowBlock / 2) / kRowBlock * kRowBlock, static_cast<std::uint32_t>(n));
    };
    part_rows.assign(1, 0);
    even_cuts.assign(threads + 1, 0);
    cut_range.assign(threads, {0, 0});
    for (unsigned t = 1; t < threads; ++t) {
      const double even = static_cast<double>(t) / threads, step = kPartStep / threads;
      cut_range[t].first = static_cast<unsigned>(part_rows.size());
      for (int k = -kPartsEachSide; k <= kPartsEachSide; ++k) {
        const std::uint32_t row = cut_at(even + k * step);
        if (row > part_rows.back() && row < n) part_rows.push_back(row);
        // (At n, the cut is the end: marked, set once the parts are counted.)
        if (k == 0) even_cuts[t] = row < n ? static_cast<unsigned>(part_rows.size() - 1)
                                : std::numeric_limits<unsigned>::max();
      }
      cut_range[t].second = static_cast<unsigned>(part_rows.size());  // one past its last
    }
    part_rows.push_back(static_cast<std::uint32_t>(n));
    const unsigned parts = static_cast<unsigned>(part_rows.size() - 1);
    for (unsigned t = 1; t <= threads; ++t) even_cuts[t] = std::min(even_cuts[t], parts);
    even_cuts[threads] = parts;
    spills.resize(parts);
    sums.resize(parts);
    while (batches.size() < threads) batches.push_back(std::make_unique<Batch>());
    spill_rows.resize(parts);
    for (unsigned p = 0; p < parts; ++p) {
      std::uint32_t top = 0;  // one past the highest partner of the part's rows
      const std::uint32_t end = part_rows[p + 1];
      spill_rows[p] = end;
      // A row's partners are sorted: its last is its highest.
      for (std::uint32_t i = part_rows[p]; i < end; ++i)
        if (offsets[i + 1] > offsets[i]) {
          const std::uint32_t highest = partners[offsets[i + 1] - 1];
          top = std::max(top, highest + 1);
          if (highest >= end) spill_rows[p] = std::min(spill_rows[p], i);
        }
      Spill& s = spills[p];
      s.begin = end;
      s.size = top > s.begin ? top - s.begin : 0;
      s.values.assign(std::size_t{s.size} * stride, 0.0);
      s.touched.assign((s.size + 63) / 64, 0);
      // Spills of a list with far partners (grains in no spatial order) would keep all that
      // memory: give back what is much more than needed.
      if (s.values.capacity() > 2 * s.values.size() + 1024) s.values.shrink_to_fit();
    }
    reach_before.assign(parts + 1, 0);
    for (unsigned p = 0; p < parts; ++p) reach_before[p + 1] = std::max(reach_before[p], spills[p].end());
    assign(cuts_for(offsets));
  }
  // Thread t does the parts [cuts[t], cuts[t + 1]).
  void assign(const std::vector<unsigned>& cuts) {
    thread_parts = cuts;
    rows.resize(threads + 1);
    for (unsigned t = 0; t <= threads; ++t) rows[t] = part_rows[thread_parts[t]];
  }
  // The listed pairs of thread t's rows (after a partition).
  std::uint64_t thread_pairs(unsigned t) const {
    const auto offsets = neighbors.offsets();
    return offsets[rows[t + 1]] - offsets[rows[t]];
  }

  // The split's balance. Each thread's seconds per listed pair in its rows, walls and kicks
  // (its waits left out), measured over the evaluations since the last balance; the split gives
  // each thread a share of the pairs in proportion to its speed, to the nearest cut within
  // reach. Measured once kBalanceEvery evaluations have passed (thread 0, between evaluations,
  // while the others wait: balance), kept across list builds; fixed by Scene::thread_shares.
  static constexpr std::uint64_t kBalanceEvery = 100;
  std::vector<double> thread_shares;      // Scene::thread_shares, or empty
  std::vector<double> seconds_per_pair;   // per thread, the last measured (empty: none yet)
  std::vector<double> busy_at_balance;    // per thread: its busy seconds then (balance)
  std::uint64_t balanced_at = 0;          // the evaluation (Impl::evaluations) of the last
  // The cuts of the pairs' shares: Scene::thread_shares, else in proportion to the threads'
  // measured speeds, else even.
  std::vector<unsigned> cuts_for(std::span<const std::uint32_t> offsets) const {
    const unsigned parts = static_cast<unsigned>(part_rows.size() - 1);
    std::vector<double> speed(threads, 1.0);
    if (!thread_shares.empty())
      speed = thread_shares;
    else if (seconds_per_pair.size() == threads)
      for (unsigned t = 0; t < threads; ++t) speed[t] = 1 / seconds_per_pair[t];
    else
      return even_cuts;
    const double total_speed = std::accumulate(speed.begin(), speed.end(), 0.0);
    const double pairs = offsets[part_rows.back()];
    std::vector<unsigned> cuts(threads + 1, parts);
    cuts[0] = 0;
    double before = 0;  // the speeds of the threads before t
    for (unsigned t = 1; t < threads; ++t) {
      before += speed[t - 1];
      const double target = pairs * before / total_speed;
      const auto [lo, hi] = cut_range[t];
      unsigned best = std::max(even_cuts[t], cuts[t - 1]);
      for (unsigned b = std::max(lo, cuts[t - 1]); b < hi; ++b)
        if (std::abs(offsets[part_rows[b]] - target) < std::abs(offsets[part_rows[best]] - target)) best = b;
      cuts[t] = best;
    }
    return cuts;
  }
  // busy_seconds(t): thread t's seconds so far in its rows, walls and kicks (PhaseClock).
  template <typename BusySeconds>
  void balance(BusySeconds&& busy_seconds) {
    if (!thread_shares.empty() || threads < 2) return;
    if (busy_at_balance.size() != threads) {
      busy_at_balance.assign(threads, 0.0);
      for (unsigned t = 0; t < threads; ++t) busy_at_balance[t] = busy_seconds(t);
      balanced_at = evaluations;
      return;
    }
    if (evaluations < balanced_at + kBalanceEvery) return;
    std::vector<double> cost(threads);
    for (unsigned t = 0; t < threads; ++t) {
      const double busy = busy_seconds(t), spent = busy - busy_at_balance[t];
      busy_at_balance[t] = busy;
      const double pairs = static_cast<double>(thread_pairs(t));
      cost[t] = spent > 0 && pairs > 0 ? spent / pairs : 0;
    }
    balanced_at = evaluations;
    if (std::find(cost.begin(), cost.end(), 0.0) != cost.end()) return;  // a thread with no work
    seconds_per_pair = cost;
    const std::vector<unsigned> cuts = cuts_for(neighbors.offsets());
    if (cuts != thread_parts) assign(cuts);
  }
};

Simulation::Simulation(Scene scene) : scene_(std::move(scene)) {
  const FullTeams teams(Impl::thread_count(scene_));
  if (!teams.why_not().empty()) throw std::invalid_argument(teams.why_not());
  if (!scene_.thread_shares.empty()) {
    bool positive = true;
    for (double share : scene_.thread_shares) positive = positive && std::isfinite(share) && share > 0;
    if (scene_.thread_shares.size() != scene_.threads || !positive)
      throw std::invalid_argument("thread_shares: " + std::to_string(scene_.thread_shares.size()) +
                                  " values for " + std::to_string(scene_.threads) +
                                  " threads; give one finite value > 0 per thread, or none");
  }
  std::vector<GrainInit> start =
      scene_.initial_grains.empty() ? random_loose_packing(scene_) : scene_.initial_grains;
  const std::size_t n = start.size();
  auto resize = [n](auto&... v) { (v.assign(n, 0.0), ...); };
  GrainArrays& g = grains_;
  resize(g.x, g.y, g.z, g.vx, g.vy, g.vz, g.wx, g.wy, g.wz, g.radius, g.mass, g.inv_mass, g.inv_inertia);
  for (std::size_t i = 0; i < n; ++i) {
    const GrainInit& s = start[i];
    if (!s.position.allFinite() || !s.velocity.allFinite() || !s.spin.allFinite())
      throw std::invalid_argument("grain " + std::to_string(i) +
                                  " of the start state: non-finite position, velocity or spin");
    if (!(s.diameter > 0) || !std::isfinite(s.diameter))
      throw std::invalid_argument("grain " + std::to_string(i) + " of the start state: diameter must be > 0");
    g.x[i] = s.position.x() - scene_.length * std::floor(s.position.x() / scene_.length);
    g.y[i] = s.position.y();
    g.z[i] = s.position.z();
    g.vx[i] = s.velocity.x();
    g.vy[i] = s.velocity.y();
    g.vz[i] = s.velocity.z();
    g.wx[i] = s.spin.x();
    g.wy[i] = s.spin.y();
    g.wz[i] = s.spin.z();
    const double d = s.diameter;
    g.radius[i] = d / 2;
    g.mass[i] = kGrainDensity * std::numbers::pi * d * d * d / 6;
    g.inv_mass[i] = 1 / g.mass[i];
    g.inv_inertia[i] = 1 / (g.mass[i] * d * d / 10);  // solid sphere: m D^2 / 10
  }
  double r_max = 0;
  for (double r : g.radius) r_max = std::max(r_max, r);
  if (scene_.length < 2 * (2 * r_max + scene_.neighbor_skin))
    throw std::invalid_argument("length must be at least twice the largest diameter plus the skin");

  impl_ = std::make_unique<Impl>(scene_);
  impl_->wall_springs.assign(n * kWallCount, Vec3::Zero());
  impl_->loads.assign(n * impl_->stride, 0.0);
  impl_->group_touched.assign((n + 7) / 8, 1);
  // Equal grains: one mass and one radius (the kernels then read neither per pair).
  impl_->monodisperse =
      std::all_of(g.mass.begin(), g.mass.end(), [&](double m) { return m == g.mass.front(); }) &&
      std::all_of(g.radius.begin(), g.radius.end(), [&](double r) { return r == g.radius.front(); });
  const double m0 = n ? g.mass.front() : 1.0;
  impl_->grain_grain = scene_.grain_grain.resolve(m0 / 2);
  impl_->grain_wall = scene_.grain_wall.resolve(m0);
  const double m_min = n ? *std::min_element(g.mass.begin(), g.mass.end()) : 1.0;
  impl_->dt_limit_grain = stability_limit(scene_.grain_grain, m_min / 2);
  impl_->dt_limit_wall = stability_limit(scene_.grain_wall, m_min);

  impl_->ids.resize(n);
  std::iota(impl_->ids.begin(), impl_->ids.end(), 0u);
  impl_->index_places();
  if (scene_.sort_interval > 0) reorder_grains();
  impl_->neighbors.build(g);
  for (auto* v : {&impl_->spring_x, &impl_->spring_y, &impl_->spring_z})
    v->assign(impl_->neighbors.partners().size(), 0.0);
  impl_->hold_all_springs();
  compute_forces(/*advance=*/false);
  const EnergyAudit e = energy();
  impl_->initial_mechanical = e.kinetic_translational + e.kinetic_rotational + e.elastic;
}

Simulation::~Simulation() = default;

std::uint64_t Simulation::steps_per_sample() const {
  return std::max<std::uint64_t>(1, std::llround(scene_.sample_interval / scene_.dt));
}

std::uint64_t Simulation::total_steps() const {
  return static_cast<std::uint64_t>(std::llround(scene_.duration / scene_.dt));
}

double Simulation::neighbor_skin() const { return impl_->neighbors.skin(); }

std::uint64_t Simulation::neighbor_rebuilds() const { return impl_->neighbors.builds(); }
NeighborBuildWork Simulation::neighbor_build_work() const { return impl_->neighbors.last_build_work(); }
std::span<const std::uint32_t> Simulation::grain_ids() const { return impl_->ids; }
std::size_t Simulation::place_of(std::uint32_t id) const { return impl_->places.at(id); }
std::size_t Simulation::contact_count() const { return impl_->contacts; }
double Simulation::deepest_overlap() const { return impl_->deepest_overlap; }

std::vector<Simulation::ThreadPhaseTimes> Simulation::thread_phase_times() const {
  std::vector<ThreadPhaseTimes> out;
  for (const Impl::PhaseClock& clock : impl_->phase_clocks) out.push_back(clock.times);
  return out;
}

std::vector<double> Simulation::thread_pair_shares() const {
  const Impl& m = *impl_;
  const auto offsets = m.neighbors.offsets();
  std::vector<double> shares(m.threads, 0.0);
  if (m.rows.size() != m.threads + 1 || offsets.empty() || offsets.back() == 0) {
    shares[0] = 1;
    return shares;
  }
  for (unsigned t = 0; t < m.threads; ++t) shares[t] = static_cast<double>(m.thread_pairs(t)) / offsets.back();
  return shares;
}

std::size_t Simulation::state_bytes() const {
  const GrainArrays& g = grains_;
  const Impl& m = *impl_;
  std::size_t bytes = 0;
  auto add = [&bytes](const auto&... v) { ((bytes += held_bytes(v)), ...); };
  add(g.x, g.y, g.z, g.vx, g.vy, g.vz, g.wx, g.wy, g.wz, g.radius, g.mass, g.inv_mass, g.inv_inertia);
  add(m.spring_x, m.spring_y, m.spring_z, m.spring_held, m.wall_springs, m.loads);
  for (const Impl::Spill& s : m.spills) add(s.values);
  return bytes + m.neighbors.bytes();
}

namespace {
// +0 in all three components (a checkpoint keeps every other spring, -0 included).
bool is_positive_zero(const Vec3& v) {
  return v.x() == 0 && v.y() == 0 && v.z() == 0 && !std::signbit(v.x()) && !std::signbit(v.y()) &&
         !std::signbit(v.z());
}
}  // namespace

// Carries the springs of pairs still listed across a rebuild; a pair that left the list was
// not in contact (its distance exceeds the skin) and loses its history.
void Simulation::carry_contact_history() {
  const NeighborList& nl = impl_->neighbors;
  Impl& m = *impl_;
  carry_springs(nl.previous_offsets(), nl.previous_partners(), m.spring_x, m.spring_y, m.spring_z);
}

// The springs of the pairs of the old list (rows old_off, partners old_part, springs
// old_s*, all in the current grain indices) that the new list holds too; the others are zero.
void Simulation::carry_springs(std::span<const std::uint32_t> old_off,
                               std::span<const std::uint32_t> old_part,
                               std::span<const double> old_sx, std::span<const double> old_sy,
                               std::span<const double> old_sz) {
  const NeighborList& nl = impl_->neighbors;
  const auto off = nl.offsets(), part = nl.partners();
  Impl& m = *impl_;
  PageIsolatedVector<double> sx(part.size(), 0.0), sy(part.size(), 0.0), sz(part.size(), 0.0);
  const std::size_t n = grains_.size();
  // Rows are independent: on the simulation's threads, each over a run of rows (on a fast
  // dilute flow, which rebuilds every few dozen steps, this was serial work of each build).
  auto carry_rows = [&](unsigned, std::size_t first, std::size_t end) {
    for (std::size_t i = first; i < end; ++i) {
      std::uint32_t a = old_off[i], b = off[i];
      while (a < old_off[i + 1] && b < off[i + 1]) {
        if (old_part[a] < part[b]) {
          ++a;
        } else if (part[b] < old_part[a]) {
          ++b;
        } else {
          sx[b] = old_sx[a], sy[b] = old_sy[a], sz[b] = old_sz[a];
          ++a, ++b;
        }
      }
    }
  };
  over_grain_runs(grain_runs(m.threads, n), n, carry_rows);
  m.spring_x.swap(sx);
  m.spring_y.swap(sy);
  m.spring_z.swap(sz);
  m.hold_all_springs();
}

// Puts the grains in memory in cell order (cell_order), with everything kept per grain but the
// loads (left in the old order: both callers compute the forces next); the springs of the listed
// pairs are returned in the new indices (rows i < j, partners sorted), for the build that must
// follow (step()). A pair whose grains swap order flips its spring: the spring is i's tangential
// displacement relative to j.
Simulation::PairSprings Simulation::reorder_grains() {
  GrainArrays& g = grains_;
  Impl& m = *impl_;
  m.loads_are_weights = false;  // the loads stay where they are, the grains move
  const std::size_t n = g.size();
  double r_max = 0;
  for (double r : g.radius) r_max = std::max(r_max, r);
  // Cells of one diameter, not of the list's reach: the order must not depend on the skin, which
  // changes no trajectory.
  const std::vector<std::uint32_t> order = cell_order(g, scene_.length, scene_.width, 2 * r_max);
  std::vector<std::uint32_t> rank(n);
  for (std::size_t k = 0; k < n; ++k) rank[order[k]] = static_cast<std::uint32_t>(k);
  // Each array gathered into a scratch of its size, then swapped with it: the scratch is the
  // next array's (no allocation, no copy of the old values first).
  PageIsolatedVector<double> scratch(n);
  for (auto* v : {&g.x, &g.y, &g.z, &g.vx, &g.vy, &g.vz, &g.wx, &g.wy, &g.wz, &g.radius, &g.mass,
                  &g.inv_mass, &g.inv_inertia}) {
    for (std::size_t k = 0; k < n; ++k) scratch[k] = (*v)[order[k]];
    v->swap(scratch);
  }
  auto permute = [&](auto& v, std::size_t per) {
    std::remove_reference_t<decltype(v)> out(v.size());
    for (std::size_t k = 0; k < n; ++k)
      for (std::size_t c = 0; c < per; ++c) out[k * per + c] = v[std::size_t{order[k]} * per + c];
    v.swap(out);
  };
  permute(m.ids, 1);
  m.index_places();
  permute(m.wall_springs, kWallCount);
  // Not the loads: compute_forces rewrites every grain's before the kicks read them.

  PairSprings out;
  const auto off = m.neighbors.offsets(), part = m.neighbors.partners();
  if (off.size() != n + 1) return out;  // no list yet (construction)
  // The non-zero springs under the new indices, rows i < j (a spring changes sign with the
  // pair's orientation): counted per row, placed, then each row sorted by partner, O(pairs).
  auto held = [&](std::uint32_t k) { return !is_positive_zero(Vec3(m.spring_x[k], m.spring_y[k], m.spring_z[k])); };
  out.offsets.assign(n + 1, 0);
  for (std::uint32_t i = 0; i < n; ++i)
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k)
      if (held(k)) ++out.offsets[std::min(rank[i], rank[part[k]]) + 1];
  for (std::size_t i = 0; i < n; ++i) out.offsets[i + 1] += out.offsets[i];
  const std::size_t springs = out.offsets[n];
  out.partners.resize(springs), out.x.resize(springs), out.y.resize(springs), out.z.resize(springs);
  std::vector<std::uint32_t> next(out.offsets.begin(), out.offsets.end() - 1);
  for (std::uint32_t i = 0; i < n; ++i)
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) {
      if (!held(k)) continue;
      const std::uint32_t a = rank[i], b = rank[part[k]];
      const double sign = a < b ? 1.0 : -1.0;
      const std::uint32_t at = next[std::min(a, b)]++;
      out.partners[at] = std::max(a, b);
      out.x[at] = sign * m.spring_x[k], out.y[at] = sign * m.spring_y[k], out.z[at] = sign * m.spring_z[k];
    }
  // Rows are short (a few contacts): an insertion sort by partner, the springs moving along.
  for (std::size_t i = 0; i < n; ++i)
    for (std::uint32_t p = out.offsets[i] + 1; p < out.offsets[i + 1]; ++p)
      for (std::uint32_t q = p; q > out.offsets[i] && out.partners[q - 1] > out.partners[q]; --q) {
        std::swap(out.partners[q - 1], out.partners[q]);
        std::swap(out.x[q - 1], out.x[q]), std::swap(out.y[q - 1], out.y[q]), std::swap(out.z[q - 1], out.z[q]);
      }
  return out;
}

template <TangentialLaw GrainLaw, bool kGrainFriction, TangentialLaw WallLaw, bool kWallFriction,
          bool kAudit, typename AfterForces, typename Next>
void Simulation::compute_forces_impl(bool advance, AfterForces&& after_forces, bool after_every_thread, Next&& next) {
  using L = LoadLayout<kAudit>;
  constexpr int kStride = L::kStride;
  GrainArrays& g = grains_;
  Impl& m = *impl_;
  const std::size_t n = g.size();
  const double dt = advance ? scene_.dt : 0.0;  // the start state's forces move no spring
  const Vec3 gravity = scene_.gravity_vector();
  const auto offsets = m.neighbors.offsets();
  const auto partners = m.neighbors.partners();
  const double length = scene_.length;
  const bool monodisperse = m.monodisperse;
  const bool clip_grain = scene_.grain_grain.clip_attractive_normal;
  const bool clip_wall = scene_.grain_wall.clip_attractive_normal;
  if (m.partitioned_build != m.neighbors.builds()) m.partition(n, offsets, partners);
  const unsigned threads = m.threads;
  // What an evaluation takes over from the kicks before it, at its start (the region may run
  // several): whether they left the loads at the weights (the sums below overwrite them; step()
  // says when kicks left weights), and whether it marks the groups it adds to (those kicks read
  // the last evaluation's marks).
  bool loads_are_weights = false;
  auto begin_evaluation = [&] {
    loads_are_weights = m.loads_are_weights;
    m.loads_are_weights = false;
    m.mark_touched = m.mark_touched_next;
  };
  begin_evaluation();
  const double* const radius = g.radius.data();
  double* const loads = m.loads.data();
  constexpr bool kGrainHistory = kGrainFriction && GrainLaw == TangentialLaw::kHistory;
  constexpr bool kWallHistory = kWallFriction && WallLaw == TangentialLaw::kHistory;

  // A grain's loads as kVectors vectors of kWidth doubles, in LoadLayout's order: what a
  // contact adds to a grain is a few vector additions (GCC 12 left the loops over the values
  // scalar wherever the row's running sum was kept in registers).
  constexpr int kWidth = kStride % 4 == 0 ? 4 : 2;
  using Lanes = std::conditional_t<kWidth == 4, Lanes4, Lanes2>;
  constexpr int kVectors = kStride / kWidth;
  struct LoadVectors {
    Lanes v[kVectors];
  };
  auto add_into = [](double* at, const LoadVectors& add, int vectors) {
    for (int k = 0; k < vectors; ++k) {
      Lanes sofar;
      std::memcpy(&sofar, at + k * kWidth, sizeof sofar);
      sofar += add.v[k];
      std::memcpy(at + k * kWidth, &sofar, sizeof sofar);
    }
  };
  // Adds a contact's results to grain i (+, into row_i, the running sum of its row, or else
  // in place) and to grain j (-; only when j is a grain): the force, the dissipative normal
  // force, the tangential force and the torque -R n x F_t (radii r_i, r_j, D). Grain i is
  // always the thread's own; j's sums go in place when the thread owns j, else into its spill
  // (added after the loop, in thread order). A frictionless contact adds only the vectors up to
  // kFrictionless: the zeros it adds beyond leave every sum as it was (all start at +0).
  // kEqualRadii: r_i == r_j, so j's torque is i's, and j's vectors are i's with the forces'
  // signs flipped (x * -1 is -x and x * 1 is x, bit for bit: the sums of the general form).
  // The groups' marks of an evaluation that marks them (Impl::group_touched), else null.
  auto marks = [&m] { return m.mark_touched ? m.group_touched.data() : nullptr; };
  auto add_contact = [loads, add_into]<bool kFriction, bool kEqualRadii, std::size_t N>(
                         const ContactBatch<N>& b, std::size_t q, std::uint32_t i, double r_i,
                         LoadVectors* row_i, std::uint32_t j, double r_j, bool j_is_grain,
                         std::uint32_t end, Impl::Spill& spill) {
    const double nx = b.nx[q], ny = b.ny[q], nz = b.nz[q];
    const double f_n = b.normal[q], d = kAudit ? b.normal_dissipative[q] : 0.0;
    const double tfx = b.tx[q], tfy = b.ty[q], tfz = b.tz[q];
    const double fx = f_n * nx + tfx, fy = f_n * ny + tfy, fz = f_n * nz + tfz;
    const double dnx = d * nx, dny = d * ny, dnz = d * nz;
    constexpr int kUsed = kFriction ? kVectors : (L::kFrictionless + kWidth - 1) / kWidth;
    double tx, ty, tz;
    contact_torque(r_i, nx, ny, nz, tfx, tfy, tfz, tx, ty, tz);
    LoadVectors to_i;
    if constexpr (kAudit)
      to_i.v[0] = Lanes{fx, fy, fz, dnx}, to_i.v[1] = Lanes{dny, dnz, tfx, tfy},
      to_i.v[2] = Lanes{tfz, tx, ty, tz};
    else
      to_i.v[0] = Lanes{fx, fy}, to_i.v[1] = Lanes{fz, tx}, to_i.v[2] = Lanes{ty, tz};
    if (row_i) {
      for (int k = 0; k < kUsed; ++k) row_i->v[k] += to_i.v[k];
    } else {
      add_into(loads + std::size_t{i} * kStride, to_i, kUsed);
    }
    if (!j_is_grain) return;
    LoadVectors to_j;
    if constexpr (kEqualRadii) {
      if constexpr (kAudit)
        to_j.v[0] = -to_i.v[0], to_j.v[1] = -to_i.v[1], to_j.v[2] = to_i.v[2] * Lanes{-1, 1, 1, 1};
      else
        to_j.v[0] = -to_i.v[0], to_j.v[1] = to_i.v[1] * Lanes{-1, 1}, to_j.v[2] = to_i.v[2];
    } else {
      // j receives -F_t at +R_j n: the same torque per unit radius.
      contact_torque(r_j, nx, ny, nz, tfx, tfy, tfz, tx, ty, tz);
      if constexpr (kAudit)
        to_j.v[0] = -to_i.v[0], to_j.v[1] = -to_i.v[1], to_j.v[2] = Lanes{-tfz, tx, ty, tz};
      else
        to_j.v[0] = -to_i.v[0], to_j.v[1] = Lanes{-fz, tx}, to_j.v[2] = Lanes{ty, tz};
    }
    double* load_j = loads + std::size_t{j} * kStride;
    if (j >= end) {
      const std::uint32_t k = j - spill.begin;
      load_j = spill.values.data() + std::size_t{k} * kStride;
      // The grain's first contact of the evaluation in the spill stores its values (and zeros
      // beyond kUsed) over what the last evaluation left there: the spill is never cleared,
      // and its readers add only the touched grains' values.
      if (!spill.touched_at(k)) {
        spill.touch(k);
        for (int v = 0; v < kVectors; ++v) {
          // + 0: the sum a cleared spill made, 0 + x, which is +0 where x is -0.
          const Lanes value = v < kUsed ? to_j.v[v] + Lanes{} : Lanes{};
          std::memcpy(load_j + v * kWidth, &value, sizeof value);
        }
        return;
      }
    }
    add_into(load_j, to_j, kUsed);
  };
  auto add_sums = [](Impl::Sums& sums, const auto& b, std::size_t q, double reach,
                     std::uint32_t i, std::uint32_t j, bool may_be_deeper = true) {
    ++sums.contacts;
    sums.elastic += b.elastic[q];
    if constexpr (kAudit) {  // what only the audit's losses read
      sums.springs += b.spring_energy[q];
      sums.tangential_damping += b.tangential_damping[q];
    }
    if (may_be_deeper && b.overlap[q] > sums.deepest * reach) {
      sums.deepest = b.overlap[q] / reach;
      sums.deepest_i = i;
      sums.deepest_j = j;
    }
  };

  // Part p's rows, on thread t, in three runs: first the rows that spill (Impl::spill_rows, the
  // last of the part), then those no earlier part reads, then those it does (Impl::
  // reach_before, the first of the part); runs [run_from, run_to) of them (a thread does the
  // first runs of its parts that spill onto the next thread's grains before the rest, and the
  // parts, or the last run of the part, that the previous threads' spills reach after the
  // rest: `rows` below). The part's spill is complete after its first
  // run: then, unless `spilled` is 0, it is published as that evaluation's (Impl::rows_done):
  // the next parts' threads may add it and kick their grains, which none of the part's
  // remaining rows reads. The runs' order is the part's own, whichever thread does it.
  // kMark: whether the evaluation marks the groups it adds to (Impl::mark_touched), in a copy
  // of its own: with a test per block, a dense bed, which never marks, lost about 1 %.
  auto body = [&]<bool kMark>(unsigned t, unsigned part, std::uint64_t spilled, int run_from, int run_to) {
    const std::uint32_t first = m.part_rows[part], end = m.part_rows[part + 1];
    [[maybe_unused]] std::uint16_t* const touched = m.group_touched.data();
    Impl::Spill& spill = m.spills[part];
    if (run_from == 0) {
      // Each grain's loads start from its weight (and zeros), in one pass, unless the kicks
      // already left them so.
      if (!loads_are_weights)
        for (std::uint32_t i = first; i < end; ++i)
          start_loads<kAudit>(loads + std::size_t{i} * kStride, g.mass[i], gravity);
      // Every load holds its weight now, whether the kicks left them so or the loop above did.
      if constexpr (kMark) std::fill(touched + first / 8, touched + (end + 7) / 8, std::uint16_t{0});
      // The spill's marks cleared: its values are stored at each grain's first touch.
      std::fill(spill.touched.begin(), spill.touched.end(), 0);
    }
    Impl::Sums sums = run_from == 0 ? Impl::Sums{} : m.sums[part];
    Impl::Batch& b = *m.batches[t];
    // Local copies: accessed through the closure, the arrays' addresses would be reloaded at
    // every use (a byte store may alias them) and the loops would not vectorise.
    double* const spring_x = m.spring_x.data();
    double* const spring_y = m.spring_y.data();
    double* const spring_z = m.spring_z.data();
    std::uint8_t* const spring_held = m.spring_held.data();
    const std::uint32_t* const pair_row = m.neighbors.pair_rows().data();
    const double* const x = g.x.data();
    const double* const y = g.y.data();
    const double* const z = g.z.data();
    const double* const radius = g.radius.data();
    const double* const vx = g.vx.data();
    const double* const vy = g.vy.data();
    const double* const vz = g.vz.data();
    const double* const wx = g.wx.data();
    const double* const wy = g.wy.data();
    const double* const wz = g.wz.data();
    const std::uint32_t* const partner = partners.data();
    const double period = length;
    // Equal grains: no radius to gather per pair (two of the test's eight gathers).
    const double uniform_radius = monodisperse && n ? radius[0] : 0.0;
    const double uniform_reach = uniform_radius + uniform_radius;
    // The contacts of a row, summed here and added to the row's grain once the row is done (a
    // row's sum does not depend on which open pairs the list holds). No pair has j == i, and
    // rows come in order within each of the thread's two runs of rows (below).
    std::uint32_t row = first;
    LoadVectors row_sum{};
    auto flush_row = [&] {
      if (row >= end) return;  // a thread without grains
      add_into(loads + std::size_t{row} * kStride, row_sum, kVectors);
      row_sum = LoadVectors{};
    };

    // The thread's pairs in blocks, three loops each: the first (find_contacts.hpp) finds the
    // pairs in contact, about half of a dense bed's list in no predictable pattern, and which
    // contacts have opened since the last evaluation: their springs are dropped (an open
    // contact loses its history, and the energy left in its spring, which the audit counts as
    // lost); the second (vector lanes, gathers) evaluates the contacts; the third adds them to
    // the grains in pair order.
    constexpr std::uint32_t kBlock = Impl::Batch::capacity;
    static_assert(kBlock % 64 == 0, "find_contacts takes the block 64 pairs at a time");
    const PairTestInput pair_test{pair_row, partner, x, y, z, radius, monodisperse, uniform_reach, period};
    const PairSpringsView springs{spring_held, spring_x, spring_y, spring_z};
    // The rows that spill first (the last of the part), then those no earlier part reads, then
    // the first rows, which earlier parts read: for one thread, all rows in the second run (the
    // order of before).
    const std::uint32_t spilling = std::clamp(m.spill_rows[part], first, end);
    const std::uint32_t reached = std::clamp(m.reach_before[part], first, spilling);
    for (int run = run_from; run < run_to; ++run) {
      const std::uint32_t from = run == 0 ? spilling : run == 1 ? reached : first;
      const std::uint32_t to = run == 0 ? end : run == 1 ? spilling : reached;
      if (run > 0 && from == to) continue;
      row = from;
      const std::uint32_t k_end = offsets[to];
      for (std::uint32_t k0 = offsets[from]; k0 < k_end; k0 += kBlock) {
        const std::uint32_t size = std::min(kBlock, k_end - k0);
        alignas(64) std::uint32_t pair[kBlock + 8];
        std::uint32_t count = 0;
        // The test's separations (and squared distances) go where the normals and overlaps
        // will be: four arrays fewer in the cache for a block. Its stores of whole vectors past
        // the last contact fit the batch's arrays (ContactBatch::kLength).
        static_assert(Impl::Batch::kLength >= kBlock + 8, "room for the contact test's last vector");
        for (std::uint32_t p0 = 0; p0 < size; p0 += 64)
          count += find_contacts<kGrainHistory>(
              pair_test, k0 + p0, std::min(64u, size - p0), pair + count, springs,
              {b.nx + count, b.ny + count, b.nz + count, b.overlap + count});
        // The contacts' normals from the test's separations, in vector lanes (no loads but
        // these), and equal grains' overlaps; the distance waits in overlap for the radii of
        // unequal grains.
#pragma omp simd
        for (std::uint32_t q = 0; q < count; ++q) {
          const double dist = std::sqrt(b.overlap[q]);
          const double inv_dist = 1 / dist;
          b.nx[q] = b.nx[q] * inv_dist, b.ny[q] = b.ny[q] * inv_dist, b.nz[q] = b.nz[q] * inv_dist;
          b.overlap[q] = monodisperse ? uniform_reach - dist : dist;
        }
        for (std::uint32_t q = 0; q < count; ++q) {
          const std::uint32_t k = pair[q], i = pair_row[k], j = partner[k];
          const double nx = b.nx[q], ny = b.ny[q], nz = b.nz[q];
          // Scalar: GCC 12's vector form of this loop gathers, and gathers are no faster than
          // scalar loads on Zen 4 or Zen 5 (0.95 measured in the tenth session,
          // docs/performance.md).
          const double ri = monodisperse ? uniform_radius : radius[i];
          const double rj = monodisperse ? uniform_radius : radius[j];
          if (!monodisperse) b.overlap[q] = ri + rj - b.overlap[q];
          // Without friction spins never change and only the normal part of the contact points'
          // relative velocity matters, which they do not touch.
          double vrx = vx[i] - vx[j], vry = vy[i] - vy[j], vrz = vz[i] - vz[j];
          if constexpr (kGrainFriction) {
            const double sx = ri * wx[i] + rj * wx[j], sy = ri * wy[i] + rj * wy[j],
                         sz = ri * wz[i] + rj * wz[j];
            to_contact_points(vrx, vry, vrz, sx, sy, sz, nx, ny, nz);
          }
          b.vx[q] = vrx, b.vy[q] = vry, b.vz[q] = vrz;
          if constexpr (kGrainHistory)
            b.sx[q] = spring_x[k], b.sy[q] = spring_y[k], b.sz[q] = spring_z[k];
        }
        if (monodisperse) {
          evaluate_contacts<GrainLaw, kGrainFriction, false, kAudit, false>(
              m.grain_grain, clip_grain, dt, count, b);
        } else {
          for (std::uint32_t q = 0; q < count; ++q) {
            const std::uint32_t i = pair_row[pair[q]], j = partner[pair[q]];
            const PairCoefficients c =
                scene_.grain_grain.resolve(g.mass[i] * g.mass[j] / (g.mass[i] + g.mass[j]));
            b.k_n[q] = c.k_n, b.gamma_n[q] = c.gamma_n, b.k_t[q] = c.k_t, b.gamma_t[q] = c.gamma_t;
          }
          evaluate_contacts<GrainLaw, kGrainFriction, true, kAudit, false>(
              m.grain_grain, clip_grain, dt, count, b);
        }
        // Equal grains in their own copy of the loop: no radius to load, one torque per contact.
        auto add_contacts = [&]<bool kEqualRadii>() {
          // Whether some contact of the block may overlap more than the deepest so far: one
          // vector pass over the overlaps instead of a test per contact (equal grains share one
          // reach; a NaN overlap is passed over either way).
          bool may_be_deeper = true;
          if constexpr (kEqualRadii) {
            double deepest = 0;
#pragma omp simd reduction(max : deepest)
            for (std::uint32_t q = 0; q < count; ++q) deepest = std::max(deepest, b.overlap[q]);
            may_be_deeper = deepest > sums.deepest * uniform_reach;
          }
          for (std::uint32_t q = 0; q < count; ++q) {
            const std::uint32_t k = pair[q], i = pair_row[k], j = partner[k];
            if constexpr (kGrainHistory)
              spring_x[k] = b.sx[q], spring_y[k] = b.sy[q], spring_z[k] = b.sz[q];
            const double r_i = kEqualRadii ? uniform_radius : radius[i];
            const double r_j = kEqualRadii ? uniform_radius : radius[j];
            add_sums(sums, b, q, r_i + r_j, i, j, may_be_deeper);
            if (i != row) flush_row(), row = i;
            add_contact.template operator()<kGrainFriction, kEqualRadii>(b, q, i, r_i, &row_sum, j,
                                                                         r_j, true, end, spill);
          }
        };
        if (monodisperse)
          add_contacts.template operator()<true>();
        else
          add_contacts.template operator()<false>();
        // The groups of the block's contacts marked apart from the additions (a test there cost
        // a dense bed 4 %); a partner beyond the thread's grains is its owner's to mark (gather).
        if constexpr (kMark)
          for (std::uint32_t q = 0; q < count; ++q) {
            const std::uint32_t k = pair[q], i = pair_row[k], j = partner[k];
            touched[i >> 3] = 1;
            if (j < end) touched[j >> 3] = 1;
          }
      }
      flush_row();
      if (run == 0 && spilled != 0) {
        Impl::Published& done = m.rows_done[part];
        done.evaluation.store(spilled, std::memory_order_release);
        done.evaluation.notify_all();
      }
    }
    m.sums[part] = sums;
  };
  // Not inlined: at the four calls of `rows` below GCC 12 inlined it and compiled the two
  // threads' rows 12 % slower (scene a, the vCPUs far apart; the same code out of line ran at
  // the speed of before: docs/performance.md, twenty-seventh session).
  auto part_rows = [&](unsigned t, unsigned part, std::uint64_t spilled, int run_from,
                       int run_to) __attribute__((noinline)) {
    if (m.mark_touched)
      body.template operator()<true>(t, part, spilled, run_from, run_to);
    else
      body.template operator()<false>(t, part, spilled, run_from, run_to);
  };
  // Thread t's parts: first the first runs of those whose spills reach the next threads'
  // grains (the rows that read them), from its last part down, so that the next thread may go
  // on from its first part as early as it can; then the rest in order, the parts the earlier
  // threads' spills reach (the rows of the grains those threads' rows read) after the others;
  // when the spills reach all its parts (one part, or a spill longer than several), the last
  // of them in two: its last run, the reached rows, after all the rest. Those rows of thread
  // t - 1 read the grains of thread t's first rows while thread t's own rows of them would read
  // them too: on these hosts a remote read takes a line its owner wrote (here the kicks'
  // positions and velocities) away from it, so the two threads took each of those lines from
  // each other over and over at the start of every step. Run last, they are read by one thread
  // at a time (scene a, vCPUs far apart: 1.11x on two threads; docs/performance.md,
  // twenty-sixth and twenty-seventh sessions). The parts only meet through their spills, added
  // after every row in part order, and a part's runs always come in their order: the same
  // sums whatever the order of the parts.
  auto rows = [&](unsigned t, std::uint64_t spilled) {
    const unsigned from = m.thread_parts[t], to = m.thread_parts[t + 1];
    unsigned early = to;  // the parts [early, to) did their first run first
    while (early > from && m.spills[early - 1].end() > m.rows[t + 1])
      part_rows(t, --early, spilled, 0, 1);
    // The grains the earlier threads' spilling rows read: [rows[t], reach_before[from]), in the
    // parts [from, reached).
    unsigned reached = from;
    while (reached < to && m.part_rows[reached] < m.reach_before[from]) ++reached;
    auto whole = [&](unsigned p) { part_rows(t, p, spilled, p < early ? 0 : 1, 3); };
    if (reached < to) {  // the others first
      for (unsigned p = reached; p < to; ++p) whole(p);
      for (unsigned p = from; p < reached; ++p) whole(p);
    } else if (from < to) {  // all of them: the last part's reached rows (its last run) last
      const unsigned split = to - 1;
      part_rows(t, split, spilled, split < early ? 0 : 1, 2);
      for (unsigned p = from; p < split; ++p) whole(p);
      part_rows(t, split, spilled, 2, 3);
    }
  };

  // Walls: only the grains the neighbour list found near a wall are tested, part by part
  // (their sums in the part's), wall by wall in the order base, y = 0, y = W (each grain's forces
  // are summed in that order whatever the threads).
  auto part_walls = [&](unsigned t, unsigned part) {
    Impl::Sums& sums = m.sums[part];
    Impl::Batch& b = *m.batches[t];
    const std::uint32_t first = m.part_rows[part], end = m.part_rows[part + 1];
    std::uint16_t* const touched = marks();
    auto one_wall = [&](Wall w, double nx, double ny, double nz, std::span<const std::uint32_t> near) {
      const auto* lo = std::lower_bound(near.data(), near.data() + near.size(), first);
      const auto* hi = std::lower_bound(lo, near.data() + near.size(), end);
      std::uint32_t grain[Impl::Batch::capacity];
      auto flush = [&](std::uint32_t count) {
        if (monodisperse) {
          evaluate_contacts<WallLaw, kWallFriction, false, kAudit, false>(m.grain_wall, clip_wall, dt, count, b);
        } else {
          for (std::uint32_t q = 0; q < count; ++q) {
            const PairCoefficients c = scene_.grain_wall.resolve(g.mass[grain[q]]);
            b.k_n[q] = c.k_n, b.gamma_n[q] = c.gamma_n, b.k_t[q] = c.k_t, b.gamma_t[q] = c.gamma_t;
          }
          evaluate_contacts<WallLaw, kWallFriction, true, kAudit, false>(m.grain_wall, clip_wall, dt, count, b);
        }
        for (std::uint32_t q = 0; q < count; ++q) {
          const std::uint32_t i = grain[q];
          if constexpr (kWallHistory) {
            Vec3& spring = m.wall_springs[i * kWallCount + w];
            spring = Vec3(b.sx[q], b.sy[q], b.sz[q]);
          }
          add_sums(sums, b, q, 2 * radius[i], i, UINT32_MAX - w);
          add_contact.template operator()<kWallFriction, false>(b, q, i, radius[i], nullptr, 0, 0.0,
                                                                false, end, m.spills[part]);
        }
        // The grains' groups marked apart from the additions (a test there cost a dense bed 4 %).
        if (touched)
          for (std::uint32_t q = 0; q < count; ++q) touched[grain[q] >> 3] = 1;
      };
      std::uint32_t count = 0;
      for (const auto* p = lo; p != hi; ++p) {
        const std::uint32_t i = *p;
        const double distance = w == kBase ? g.z[i] : w == kLeft ? g.y[i] : scene_.width - g.y[i];
        Vec3& spring = m.wall_springs[i * kWallCount + w];
        const double overlap = radius[i] - distance;
        if (overlap <= 0) {
          if constexpr (kWallHistory) spring.setZero();
          continue;
        }
        double vx = g.vx[i], vy = g.vy[i], vz = g.vz[i];
        if constexpr (kWallFriction) {
          const double r = radius[i];
          to_contact_points(vx, vy, vz, r * g.wx[i], r * g.wy[i], r * g.wz[i], nx, ny, nz);
        }
        b.nx[count] = nx, b.ny[count] = ny, b.nz[count] = nz, b.overlap[count] = overlap;
        b.vx[count] = vx, b.vy[count] = vy, b.vz[count] = vz;
        if constexpr (kWallHistory) b.sx[count] = spring.x(), b.sy[count] = spring.y(), b.sz[count] = spring.z();
        grain[count++] = i;
        if (count == Impl::Batch::capacity) flush(count), count = 0;
      }
      flush(count);
    };
    if (scene_.base) one_wall(kBase, 0, 0, 1, m.neighbors.near_wall(kBase));
    if (scene_.side_walls) {
      one_wall(kLeft, 0, 1, 0, m.neighbors.near_wall(kLeft));
      one_wall(kRight, 0, -1, 0, m.neighbors.near_wall(kRight));
    }
  };

  // What earlier parts spilled onto this part's grains, in part order: the sums are the same
  // whichever threads did the parts. Without a barrier before (evaluation > 0), each spill is
  // waited for until its part's first run of rows is done: the seconds waited are returned.
  auto part_gather = [&](unsigned part, std::uint64_t evaluation) {
    const std::uint32_t first = m.part_rows[part], end = m.part_rows[part + 1];
    std::uint16_t* const touched = marks();
    double waited = 0;
    for (unsigned u = 0; u < part; ++u) {
      Impl::Spill& s = m.spills[u];
      const std::uint32_t lo = std::max(first, s.begin);
      const std::uint32_t hi = std::min(end, s.end());
      if (lo >= hi) continue;
      if (evaluation > 0) {
        const std::atomic<std::uint64_t>& done = m.rows_done[u].evaluation;
        if (done.load(std::memory_order_acquire) != evaluation) {
          const auto from = std::chrono::steady_clock::now();
          wait_for(done, evaluation);
          waited += std::chrono::duration<double>(std::chrono::steady_clock::now() - from).count();
        }
      }
      // Only the touched grains' values, read and left as they are: the spill's own part
      // stores over them at its next evaluation (add_contact), so no other thread writes its
      // lines. (Cleared here as they were added, far apart vCPUs took each line twice a step;
      // cleared by their writer in a pass, 0.90: docs/performance.md, twenty-seventh session.)
      s.for_touched(lo - s.begin, hi - s.begin, [&](std::uint32_t k) {
        if (touched) touched[(s.begin + k) >> 3] = 1;
        double* const to = loads + (std::size_t{s.begin} + k) * kStride;
        const double* const from = s.values.data() + std::size_t{k} * kStride;
        for (int c = 0; c < kStride; ++c) to[c] += from[c];
      });
    }
    return waited;
  };
  auto walls = [&](unsigned t) {
    for (unsigned p = m.thread_parts[t]; p < m.thread_parts[t + 1]; ++p) part_walls(t, p);
  };
  auto gather = [&](unsigned t, std::uint64_t evaluation) {
    double waited = 0;
    for (unsigned p = m.thread_parts[t]; p < m.thread_parts[t + 1]; ++p) waited += part_gather(p, evaluation);
    return waited;
  };

  // Each phase timed per thread (a few clock reads a step) when there are several:
  // thread_phase_times().
  using Clock = std::chrono::steady_clock;
  if (m.phase_clocks.size() != threads) m.phase_clocks.assign(threads, {});
  auto seconds = [](Clock::time_point from, Clock::time_point to) {
    return std::chrono::duration<double>(to - from).count();
  };
  // The evaluation's totals, once every thread's sums are final.
  auto total_sums = [&] {
    double elastic = 0, springs = 0, tangential_damping = 0;
    std::size_t contacts = 0;
    double deepest = 0;
    std::uint32_t deepest_i = 0, deepest_j = 0;
    for (const Impl::Sums& s : m.sums) {  // in part order
      elastic += s.elastic;
      springs += s.springs;
      tangential_damping += s.tangential_damping;
      contacts += s.contacts;
      if (s.deepest > deepest) {
        deepest = s.deepest;
        deepest_i = s.deepest_i;
        deepest_j = s.deepest_j;
      }
    }
    m.elastic = elastic;
    m.dissipated.tangential_damping += tangential_damping;
    // The springs' energy changed without work (resets, opened contacts) or with the work the
    // tangential forces do in the kicks: either way, what they do not keep is lost.
    m.add_tangential_loss(m.spring_energy - springs);
    m.spring_energy = springs;
    m.contacts = contacts;
    m.mark_touched_next = 4 * contacts < g.size();
    m.deepest_overlap = deepest;
    m.deepest_i = deepest_i;
    m.deepest_j = deepest_j;
  };

  if (threads > 1) {
    // Each grain's sum: its part's rows' and its own row's contributions, its walls, then the
    // spills of earlier parts, in part order, in both forms of the region below (the same bits
    // whichever runs).
    std::uint64_t evaluation = after_every_thread ? 0 : ++m.evaluations;
    if (m.rows_done_parts != m.spills.size()) {
      m.rows_done.reset(new Impl::Published[m.spills.size()]);
      m.rows_done_parts = m.spills.size();
    }
    if (!m.kicked) m.kicked.reset(new Impl::Published[threads]);
    // Without barriers, the region runs evaluations until `next` (thread 0, once every thread
    // has kicked) says to stop: a fork and a join per step cost the threads about 3 us on
    // these hosts with libgomp's default waits, and tens of microseconds with passive ones
    // (docs/performance.md, nineteenth session). What `next` throws ends the region and is
    // thrown after it.
    bool another = false;
    std::exception_ptr failure;
#ifdef _OPENMP
#pragma omp parallel num_threads(threads)
    {
      const unsigned t = static_cast<unsigned>(omp_get_thread_num());
      Impl::PhaseClock& clock = m.phase_clocks[t];
      ThreadPhaseTimes& times = clock.times;
      do {
        const Clock::time_point start = Clock::now();
        rows(t, evaluation);  // 0 with the barriers: nothing published
        const Clock::time_point rows_done = Clock::now();
        times.rows += seconds(start, rows_done);
        if (after_every_thread) {
#pragma omp barrier
          const Clock::time_point walls_start = Clock::now();
          walls(t);
          gather(t, 0);
          const Clock::time_point walls_done = Clock::now();
#pragma omp barrier
          const Clock::time_point kicks_start = Clock::now();
          times.wait_rows += seconds(rows_done, walls_start), times.walls += seconds(walls_start, walls_done);
          times.wait_walls += seconds(walls_done, kicks_start);
          after_forces(t);
          clock.end = Clock::now();
          const double carried = std::exchange(clock.carry_wait, 0.0);
          times.kicks += seconds(kicks_start, clock.end) - carried, times.wait_end += carried;
          break;
        }
        // No barrier: thread t's grains are final once its walls and the spills onto them are.
        // Nothing else of this evaluation is read before every thread has kicked: a thread's
        // rows read only grains from its first row on; those that read grains beyond its
        // range ran first, and the grains' owners wait for the spill published after them
        // (body, end of its first run of rows) before they kick.
        walls(t);
        const double waited = gather(t, evaluation);
        const Clock::time_point kicks_start = Clock::now();
        times.wait_rows += waited, times.walls += seconds(rows_done, kicks_start) - waited;
        after_forces(t);
        clock.end = Clock::now();
        const double carried = std::exchange(clock.carry_wait, 0.0);
        times.kicks += seconds(kicks_start, clock.end) - carried, times.wait_end += carried;
        // Thread 0 ends the step (and may begin the next) once all have kicked; the others
        // wait for it, then read whether there is another evaluation, and which.
        if (t == 0) {
          for (unsigned u = 1; u < threads; ++u) wait_for(m.kicked[u].evaluation, evaluation);
          const Clock::time_point all_kicked = Clock::now();
          for (Impl::PhaseClock& c : m.phase_clocks) c.times.wait_end += seconds(c.end, all_kicked);
          const std::uint64_t ended = evaluation;
          another = false;
          try {
            total_sums();
            m.balance([&](unsigned u) {
              const ThreadPhaseTimes& times = m.phase_clocks[u].times;
              return times.rows + times.walls + times.kicks;
            });
            another = next();
          } catch (...) {
            failure = std::current_exception();
          }
          if (another) {
            evaluation = ++m.evaluations;
            begin_evaluation();
          }
          m.stepped.evaluation.store(ended, std::memory_order_release);
          m.stepped.evaluation.notify_all();
        } else {
          const std::uint64_t ended = evaluation;
          m.kicked[t].evaluation.store(ended, std::memory_order_release);
          m.kicked[t].evaluation.notify_one();
          wait_for(m.stepped.evaluation, ended);
        }
      } while (another);
    }
#endif
    if (after_every_thread) {
      const Clock::time_point region_done = Clock::now();
      for (Impl::PhaseClock& clock : m.phase_clocks) clock.times.wait_end += seconds(clock.end, region_done);
      total_sums();
    } else if (failure) {
      std::rethrow_exception(failure);
    }
  } else {  // not timed: one thread does not wait, and perf shows its phases
    rows(0, 0);
    walls(0);
    after_forces(0u);
    total_sums();
  }
}

void Simulation::compute_forces(bool advance) {
  compute_forces(advance, [](unsigned) {}, true, [] { return false; });
}

template <typename AfterForces, typename Next>
void Simulation::compute_forces(bool advance, AfterForces&& after_forces, bool after_every_thread, Next&& next) {
  // One kernel per combination the scene needs, chosen here, not inside the contact loop: a
  // frictionless pair type computes no tangential force, history or torque; a run without the
  // energy audit keeps no dissipative or tangential sums per grain.
  using enum TangentialLaw;
  const bool gg = scene_.grain_grain.tangential == kHistory;
  const bool gw = scene_.grain_wall.tangential == kHistory;
  const bool fg = scene_.grain_grain.has_friction(), fw = scene_.grain_wall.has_friction();
  const int which = (gg ? 8 : 0) | (fg ? 4 : 0) | (gw ? 2 : 0) | (fw ? 1 : 0);
  auto with_audit = [&]<bool kAudit>() {
    switch (which) {
      case 15: return compute_forces_impl<kHistory, true, kHistory, true, kAudit>(advance, after_forces, after_every_thread, next);
      case 14: return compute_forces_impl<kHistory, true, kHistory, false, kAudit>(advance, after_forces, after_every_thread, next);
      case 13: return compute_forces_impl<kHistory, true, kViscous, true, kAudit>(advance, after_forces, after_every_thread, next);
      case 12: return compute_forces_impl<kHistory, true, kViscous, false, kAudit>(advance, after_forces, after_every_thread, next);
      case 11: case 3: return compute_forces_impl<kHistory, false, kHistory, true, kAudit>(advance, after_forces, after_every_thread, next);
      case 10: case 2: return compute_forces_impl<kHistory, false, kHistory, false, kAudit>(advance, after_forces, after_every_thread, next);
      case 9: case 1: return compute_forces_impl<kHistory, false, kViscous, true, kAudit>(advance, after_forces, after_every_thread, next);
      case 8: case 0: return compute_forces_impl<kHistory, false, kViscous, false, kAudit>(advance, after_forces, after_every_thread, next);
      case 7: return compute_forces_impl<kViscous, true, kHistory, true, kAudit>(advance, after_forces, after_every_thread, next);
      case 6: return compute_forces_impl<kViscous, true, kHistory, false, kAudit>(advance, after_forces, after_every_thread, next);
      case 5: return compute_forces_impl<kViscous, true, kViscous, true, kAudit>(advance, after_forces, after_every_thread, next);
      default: return compute_forces_impl<kViscous, true, kViscous, false, kAudit>(advance, after_forces, after_every_thread, next);  // 4
    }
  };
  scene_.energy_audit ? with_audit.template operator()<true>() : with_audit.template operator()<false>();
}

namespace {

// A sum in eight lanes, each adding the values at the same index mod 8 in index order, then
// the lanes in order: vectorised or not, the result is the same, and it depends only on the
// values and their order. add(v, q) adds eight values at q (a multiple of 8) or one.
struct LaneSums {
  Lanes8 lane{};
  template <typename T>
  void add(T v, std::size_t q) {
    if constexpr (kIsLanes<T>)
      lane += v;
    else
      lane[q & 7] += v;
  }
  double total() const {
    double sum = 0;
    for (int l = 0; l < 8; ++l) sum += lane[l];
    return sum;
  }
};
}  // namespace

void Simulation::step(std::uint64_t count) {
  GrainArrays& g = grains_;
  Impl& m = *impl_;
  // Before anything moves: the state stays the last step's.
  const FullTeams teams(m.threads);
  if (!teams.why_not().empty()) throw SimulationError(describe(step_, time()) + ": " + teams.why_not());
  const std::size_t n = g.size();
  const double dt = scene_.dt, half = 0.5 * dt;
  const double length = scene_.length, width = scene_.width;
  const bool base = scene_.base, side_walls = scene_.side_walls;
  const Vec3 gravity = scene_.gravity_vector();
  // Half kicks with the forces of the last evaluation. The work a force does on the grains in
  // one, F . (v_before + v_after) / 2 * dt / 2, is exactly the kinetic energy it changes. The
  // audit takes the losses from these works: the normal damping is the work of the dissipative
  // part of the normal forces; the tangential losses are the work of the whole tangential
  // forces minus what the springs keep (so the tangential spring's own integration error goes
  // with them). What is left in the residual is velocity-Verlet's error on the normal springs,
  // which is bounded and O(dt^2).
  // One pass over the grains per step: the closing half kick of a step, the opening half kick
  // of the next (the same forces) and its drift, which also measures how far grains have moved
  // since the neighbour list was built. The sums the audit keeps (works, momentum) are added in
  // an order fixed by the grains' indices alone: each block of kBlock grains (blocks aligned on
  // the indices) is summed in eight fixed lanes (LaneSums), and the blocks' sums in block order.
  // So they depend neither on the compiler's vector width, nor on how steps are grouped into
  // calls, nor on which thread kicks which block: the audit and the trajectory are the same run
  // to run, and across a resume (which rebuilds the list, and so the force rows, elsewhere).
  // After a force evaluation each thread kicks the blocks of its own force rows in the same
  // parallel region (after_forces): one fork per step, and the loads it kicks with are the ones
  // it has just summed, still in its cache.
  const unsigned threads = m.threads;
  constexpr std::size_t kBlock = Impl::kRowBlock;
  // Per block: the normal and tangential works of each half kick, the momentum after the drift.
  enum : std::size_t { kNormal0, kNormal1, kTangential0, kTangential1, kMomentumX, kMomentumY,
                       kMomentumZ, kBlockSums };
  const std::size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> block_sums(blocks * kBlockSums, 0.0);
  // Spins change only through tangential forces: a frictionless scene never touches them.
  const bool rotation = scene_.grain_grain.has_friction() || scene_.grain_wall.has_friction();
  // The translation along x (D) from which a drifting pass measures each grain's displacement
  // since the list was built (Partial::reference2_max): where the middle of the grains' x
  // displacements will be after the pass's drift, extrapolated from where the last drifting pass
  // left it (`middle`: 0 after a build) as the list's age grows, since a flow moves on at the
  // same pace (a translation's reference is then exact; the last pass's middle alone lagged a
  // step of the flow behind: scene c's 0.006 D of its 0.1). A function of the positions, the
  // build's positions and the step the list was built at, so the same whether the steps come
  // in one call or several, or after a resume, which saves all three.
  auto middle_of = [](double dx_min, double dx_max) {
    const double at = 0.5 * (dx_min + dx_max);
    return std::isfinite(at) ? at : 0.0;  // no grains, or no drift
  };
  auto middle_of_positions = [&] {
    if (n == 0 || m.neighbors.builds() == 0) return 0.0;
    const auto x_built = m.neighbors.x_at_build();
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (std::size_t i = 0; i < n; ++i) {
      const double dx = nearest_image(g.x[i] - x_built[i], length);
      lo = std::min(lo, dx), hi = std::max(hi, dx);
    }
    return middle_of(lo, hi);
  };
  double middle = 0, reference = 0;
  // Before a pass that drifts, as the kicks after the force evaluation of step_ (the list's
  // age-th drift, counted from 1) or the pass that opens a call. The first drift after a build
  // starts from the build's positions: reference 0, whatever middle held.
  auto set_reference = [&] {
    const std::uint64_t age = step_ - m.built_at_step + 1;
    reference = age >= 2 ? middle * static_cast<double>(age) / static_cast<double>(age - 1) : 0.0;
  };
  struct alignas(64) Partial {
    double normal_work[2] = {0, 0}, tangential_work[2] = {0, 0};  // of each half kick
    // (the works and momenta are totals of block_sums, made once every block is done)
    double check = 0;  // sum of the velocities and spins after the first half kick of the pass
    double momentum_x = 0, momentum_y = 0, momentum_z = 0;  // after the drift, m sqrt(gD)
    // Displacements from the positions at the last build, D: the extremes of the x components
    // and the largest squared (y, z) part.
    double dx_min = std::numeric_limits<double>::infinity();
    double dx_max = -std::numeric_limits<double>::infinity(), dyz2_max = 0;
    int escaped = 0;
    // The largest squared speed of the drift, gD (NaN if a velocity is): how far any overlap
    // can grow before the next force evaluation (cannot_stop below). Tracked only for several
    // threads.
    double speed2_max = 0;
    // The largest squared displacement of a grain from its build position moved by
    // `reference` along x, D^2 (each grain's own, where dx_min, dx_max and dyz2_max bound it
    // from the extremes of different grains); +inf from a pass that does not drift.
    double reference2_max = std::numeric_limits<double>::infinity();
  };
  std::vector<Partial> partial(threads);
  // The blocks' sums in block order, carried from thread to thread after the kicks: thread t
  // adds its blocks to what thread t - 1 handed on, and the last thread holds the totals. The
  // additions are the ones a single pass over block_sums makes, in the same order, so the bits
  // do not change; but each thread's block sums stay in its own cache. (While the main thread
  // read them all after the region, each of another thread's block writes first had to take
  // its line back from the main thread's cache: that thread's kicks took 10 % longer;
  // docs/performance.md, sixteenth session.)
  struct Carried {
    Partial sums;  // only its works and momenta: the blocks'
    std::atomic<std::uint64_t> kick_pass{0};  // the pass (step of this call, from 1) it holds
  };
  std::unique_ptr<Carried[]> carried(new Carried[threads]);
  // Thread t's grains in the kick: whole blocks, from its first force row (Impl::partition puts
  // it on a block, or at n) or, when there are no rows yet, from its share of the grains, to the
  // next thread's.
  auto share_begin = [&](unsigned t, bool by_rows) -> std::size_t {
    if (t == 0) return 0;
    if (t >= threads) return n;
    if (by_rows) return m.rows[t];
    return std::min(n, n * t / threads / kBlock * kBlock);
  };
  auto for_threads = [&](auto&& range_body) {
    auto run = [&](unsigned t) {
      Partial p;
      range_body(p, share_begin(t, false), std::max(share_begin(t, false), share_begin(t + 1, false)));
      partial[t] = p;
    };
    if (threads > 1) {
#ifdef _OPENMP
#pragma omp parallel num_threads(threads)
      run(static_cast<unsigned>(omp_get_thread_num()));
#endif
    } else {
      run(0);
    }
  };
  // kKicks half kicks (1 or 2) then, if kDrift, a drift. kUniform: all grains alike (the mass
  // is a function of the diameter), so their mass and inertia are scalars, not arrays to read.
  const bool uniform = m.monodisperse && n > 0;
  auto advance = [&]<bool kRotation, bool kUniform, bool kAudit, int kKicks, bool kDrift, bool kSpeed,
                     bool kWeightsKnown>(
                     Partial& p, std::size_t first, std::size_t end) {
    using L = LoadLayout<kAudit>;
    constexpr int kStride = L::kStride;
    double* const x = g.x.data();
    double* const y = g.y.data();
    double* const z = g.z.data();
    double* const vx = g.vx.data();
    double* const vy = g.vy.data();
    double* const vz = g.vz.data();
    double* const wx = g.wx.data();
    double* const wy = g.wy.data();
    double* const wz = g.wz.data();
    const double* const mass = g.mass.data();
    const double* const inv_mass = g.inv_mass.data();
    const double* const inv_inertia = g.inv_inertia.data();
    const double mass0 = kUniform ? mass[0] : 0.0, inv_mass0 = kUniform ? inv_mass[0] : 0.0,
                 inv_inertia0 = kUniform ? inv_inertia[0] : 0.0;
    double* const loads = m.loads.data();
    // The groups the last evaluation added to, when it marked them (Impl::group_touched): read
    // only by the kick's copy of its own (kWeightsKnown), so the dense bed's kick tests nothing.
    [[maybe_unused]] const std::uint16_t* const touched = m.group_touched.data();
    const double* const x_built = m.neighbors.x_at_build().data();
    const double* const y_built = m.neighbors.y_at_build().data();
    const double* const z_built = m.neighbors.z_at_build().data();
    // A pass that drifts is followed by a force evaluation: once a grain's loads are read, they
    // are set to what that evaluation starts its sums from (Impl::loads_are_weights), while the
    // row is in the caches: the evaluation's own start, bit for bit.
    auto to_weights = [&](std::size_t from, std::size_t count) {
      for (std::size_t k = from; k < from + count; ++k)
        start_loads<kAudit>(loads + k * kStride, kUniform ? mass0 : mass[k], gravity);
    };
    const double h = half, step_dt = dt, period = length, gap = width;
    const bool has_base = base, has_sides = side_walls;
    double* const sums_of_blocks = block_sums.data();
    double check = 0, dx_min = std::numeric_limits<double>::infinity(),
           dx_max = -std::numeric_limits<double>::infinity(), dyz2_max = 0;
    int escaped = 0;
    // What the pass reduces over all grains, lane by lane (lane q mod 8 for the grains past
    // the last eight of a block), then over the lanes.
    Lanes8 checks{}, dx_mins = splat<Lanes8>(dx_min), dx_maxs = splat<Lanes8>(dx_max), dyz2_maxs{};
    Lanes8 reference2_maxs{};
    const double reference_x = reference;
    [[maybe_unused]] Lanes8 speed2_maxs{};
    Mask8 outside{};
    for (std::size_t b0 = first; b0 < end; b0 += kBlock) {
      const std::size_t size = std::min(kBlock, end - b0);
      // Per block: the works of each half kick, the momentum after the drift.
      LaneSums wn[2], wt[2], mx, my, mz;
      // The block's loads, grain-major in Impl::loads, transposed (transpose.hpp): GCC 12 does
      // not vectorise a loop over a group of twelve strided loads.
      constexpr bool kInRegisters = DEM_TRANSPOSE_IN_REGISTERS != 0;
      alignas(64) double block_loads[kInRegisters ? 1 : kStride][kBlock];
      if constexpr (!kInRegisters) {
        transpose_rows(loads + b0 * kStride, size, block_loads);
        if constexpr (kDrift) to_weights(b0, size);
      }
      // Eight grains at b0 + q (T = Lanes8) or one (double): written out for eight lanes, not
      // left to the vectoriser, which unrolled the block's loops completely and spilled
      // registers (about 47 instructions a grain).
      auto grains = [&]<typename T>(std::size_t q) {
        const std::size_t i = b0 + q;
        [[maybe_unused]] Lanes8 columns[kStride];
        // Eight grains no contact touched (Impl::group_touched): their loads are the weights,
        // the same values as start_loads writes, bit for bit, and are left as they are.
        [[maybe_unused]] bool weights_only = false;
#if DEM_TRANSPOSE_IN_REGISTERS
        if constexpr (kIsLanes<T>) {
          weights_only = kWeightsKnown && touched[i >> 3] == 0;
          if (weights_only) {
            const Lanes8 mi = kUniform ? splat<Lanes8>(mass0) : load_as<Lanes8>(mass + i);
            for (int c = 0; c < kStride; ++c) columns[c] = Lanes8{};
            columns[L::kFx] = mi * splat<Lanes8>(gravity.x());
            columns[L::kFy] = mi * splat<Lanes8>(gravity.y());
            columns[L::kFz] = mi * splat<Lanes8>(gravity.z());
          } else {
            transpose_eight<kStride>(loads + i * kStride, [&](int c, __m512d v) { columns[c] = v; });
          }
        }
#endif
        // kOnlyWeights: the eight grains' weights alone move them (weights_only): no torque
        // changes their spins, which are neither loaded nor stored, and no loss is done on
        // them (the works' terms, zero, are left out of the sums). Their spins were checked
        // finite by the kick that last changed them.
        auto kick_grains = [&]<bool kOnlyWeights>() {
          constexpr bool kSpins = kRotation && !kOnlyWeights, kLosses = kAudit && !kOnlyWeights;
          auto load = [&](int c) -> T {
            if constexpr (!kInRegisters)
              return load_as<T>(&block_loads[c][q]);
            else if constexpr (kIsLanes<T>)
              return columns[c];
            else
              return loads[i * kStride + c];
          };
          const T im = kUniform ? splat<T>(inv_mass0) : load_as<T>(inv_mass + i);
          const T ax = h * load(L::kFx) * im, ay = h * load(L::kFy) * im, az = h * load(L::kFz) * im;
          T ux = load_as<T>(vx + i), uy = load_as<T>(vy + i), uz = load_as<T>(vz + i);
          T sx{}, sy{}, sz{}, bx{}, by{}, bz{};
          T spins{};  // their sum after the first half kick, for checks
          if constexpr (kSpins) {
            sx = load_as<T>(wx + i), sy = load_as<T>(wy + i), sz = load_as<T>(wz + i);
            const T ii = kUniform ? splat<T>(inv_inertia0) : load_as<T>(inv_inertia + i);
            bx = h * load(L::kTx) * ii, by = h * load(L::kTy) * ii, bz = h * load(L::kTz) * ii;
          }
          auto half_kick = [&]<int kick>() {
            const T nx = ux + ax, ny = uy + ay, nz = uz + az;
            const T sumx = ux + nx, sumy = uy + ny, sumz = uz + nz;
            if constexpr (kLosses)
              wn[kick].add(load(L::kDnx) * sumx + load(L::kDny) * sumy + load(L::kDnz) * sumz, q);
            if constexpr (kSpins) {
              const T mx_ = sx + bx, my_ = sy + by, mz_ = sz + bz;
              // Torques come from the tangential forces only (normal forces pass through the
              // centres).
              if constexpr (kLosses)
                wt[kick].add(load(L::kFtx) * sumx + load(L::kFty) * sumy + load(L::kFtz) * sumz +
                                 load(L::kTx) * (sx + mx_) + load(L::kTy) * (sy + my_) +
                                 load(L::kTz) * (sz + mz_),
                             q);
              sx = mx_, sy = my_, sz = mz_;
              if constexpr (kick == 0) spins = sx + sy + sz;
            }
            ux = nx, uy = ny, uz = nz;
            if constexpr (kick == 0) {
              const T check_of_grain = spins + (ux + uy + uz);
              if constexpr (kIsLanes<T>)
                checks += check_of_grain;
              else
                checks[q & 7] += check_of_grain;
            }
          };
          half_kick.template operator()<0>();
          if constexpr (kKicks == 2) half_kick.template operator()<1>();
          store_as(vx + i, ux), store_as(vy + i, uy), store_as(vz + i, uz);
          if constexpr (kSpins) store_as(wx + i, sx), store_as(wy + i, sy), store_as(wz + i, sz);
          if constexpr (kDrift) {
            const T xn = wrap_into_period(load_as<T>(x + i) + step_dt * ux, period);
            const T yn = load_as<T>(y + i) + step_dt * uy, zn = load_as<T>(z + i) + step_dt * uz;
            store_as(x + i, xn), store_as(y + i, yn), store_as(z + i, zn);
            const T mi = kUniform ? splat<T>(mass0) : load_as<T>(mass + i);
            mx.add(mi * ux, q), my.add(mi * uy, q), mz.add(mi * uz, q);
            // Written so that NaN fails too.
            auto inside = (xn >= 0.0) & (xn < period) & finite(yn + zn);
            if (has_sides) inside = inside & (yn >= 0.0) & (yn <= gap);
            if (has_base) inside = inside & (zn >= 0.0);
            const T dx = nearest_image(xn - load_as<T>(x_built + i), period);
            const T dy = yn - load_as<T>(y_built + i), dz = zn - load_as<T>(z_built + i);
            const T dyz2 = dy * dy + dz * dz;
            const T dr = dx - splat<T>(reference_x), reference2 = dr * dr + dyz2;
            [[maybe_unused]] const T speed2 = kSpeed ? ux * ux + uy * uy + uz * uz : T{};
            if constexpr (kIsLanes<T>) {
              outside = outside | ~inside;
              dx_mins = select(dx < dx_mins, dx, dx_mins), dx_maxs = select(dx_maxs < dx, dx, dx_maxs);
              dyz2_maxs = select(dyz2_maxs < dyz2, dyz2, dyz2_maxs);
              reference2_maxs = select(reference2_maxs < reference2, reference2, reference2_maxs);
              // Written so that a NaN speed is kept.
              if constexpr (kSpeed) speed2_maxs = select(!(speed2 <= speed2_maxs), speed2, speed2_maxs);
            } else {
              const std::size_t l = q & 7;
              if (!inside) outside[l] = -1;
              dx_mins[l] = std::min(dx_mins[l], dx), dx_maxs[l] = std::max(dx_maxs[l], dx);
              dyz2_maxs[l] = std::max(dyz2_maxs[l], dyz2);
              reference2_maxs[l] = std::max(reference2_maxs[l], reference2);
              if constexpr (kSpeed)
                if (!(speed2 <= speed2_maxs[l])) speed2_maxs[l] = speed2;
            }
          }
          if constexpr (kDrift && kInRegisters) {
            if constexpr (kIsLanes<T>) {
              if (!kOnlyWeights) to_weights(i, 8);
            } else {
              to_weights(i, 1);  // a block's last grains, fewer than eight
            }
          }
        };
        if constexpr (kWeightsKnown && kIsLanes<T>) {
          if (weights_only) return kick_grains.template operator()<true>();
        }
        kick_grains.template operator()<false>();
      };
      std::size_t q = 0;
#pragma GCC unroll 1
      for (; q + 8 <= size; q += 8) grains.template operator()<Lanes8>(q);
      for (; q < size; ++q) grains.template operator()<double>(q);
      double* const out = sums_of_blocks + b0 / kBlock * kBlockSums;
      for (int kick = 0; kick < kKicks; ++kick) {
        out[kNormal0 + kick] = kAudit ? wn[kick].total() : 0;
        out[kTangential0 + kick] = kAudit && kRotation ? wt[kick].total() : 0;
      }
      if constexpr (kDrift)
        out[kMomentumX] = mx.total(), out[kMomentumY] = my.total(), out[kMomentumZ] = mz.total();
    }
    double speed2_max = 0, reference2_max = kDrift ? 0.0 : std::numeric_limits<double>::infinity();
    for (int l = 0; l < 8; ++l) {
      reference2_max = std::max(reference2_max, reference2_maxs[l]);
      check += checks[l];
      dx_min = std::min(dx_min, dx_mins[l]), dx_max = std::max(dx_max, dx_maxs[l]);
      dyz2_max = std::max(dyz2_max, dyz2_maxs[l]);
      escaped |= outside[l] != 0;
      if (!(speed2_maxs[l] <= speed2_max)) speed2_max = speed2_maxs[l];
    }
    p = Partial{{0, 0}, {0, 0}, check, 0, 0, 0, dx_min, dx_max, dyz2_max, escaped, speed2_max, reference2_max};
  };
  // One thread's blocks of a pass, with the kernel the scene needs.
  const bool audit = scene_.energy_audit;
  // A pass that drifts measures the grains' largest speed when there are several threads.
  const bool track_speed = threads > 1;
  // Whether the last evaluation marked the groups it added to (Impl::mark_touched).
  auto weights_known = [&](auto&& kick) {
    if (m.mark_touched)
      kick.template operator()<true>();
    else
      kick.template operator()<false>();
  };
  auto advance_range = [&]<int kKicks, bool kDrift>(Partial& p, std::size_t a, std::size_t b) {
    auto run = [&]<bool kRotation, bool kUniform>() {
      auto with_speed = [&]<bool kAudit>() {
        if (kDrift && track_speed)
          weights_known([&]<bool kKnown>() {
            advance.template operator()<kRotation, kUniform, kAudit, kKicks, kDrift, kDrift, kKnown>(p, a, b);
          });
        else
          weights_known([&]<bool kKnown>() {
            advance.template operator()<kRotation, kUniform, kAudit, kKicks, kDrift, false, kKnown>(p, a, b);
          });
      };
      audit ? with_speed.template operator()<true>() : with_speed.template operator()<false>();
    };
    if (rotation)
      uniform ? run.template operator()<true, true>() : run.template operator()<true, false>();
    else
      uniform ? run.template operator()<false, true>() : run.template operator()<false, false>();
  };
  // Adds the sums of blocks [from, to) to `sum`, in block order.
  auto add_blocks = [&]<int kKicks, bool kDrift>(Partial& sum, std::size_t from, std::size_t to) {
    for (std::size_t b = from; b < to; ++b) {
      const double* const in = &block_sums[b * kBlockSums];
      for (int kick = 0; kick < kKicks; ++kick) {
        sum.normal_work[kick] += in[kNormal0 + kick];
        sum.tangential_work[kick] += in[kTangential0 + kick];
      }
      if constexpr (kDrift) {
        sum.momentum_x += in[kMomentumX], sum.momentum_y += in[kMomentumY];
        sum.momentum_z += in[kMomentumZ];
      }
    }
  };
  // Thread t's kicks done (grains [a, b), whole blocks): its blocks' sums added to what thread
  // t - 1 carried, handed on to thread t + 1. Waits for thread t - 1 only if it is still kicking.
  auto carry_blocks = [&]<int kKicks, bool kDrift>(unsigned t, std::size_t a, std::size_t b,
                                                   std::uint64_t kick_pass) {
    Carried& out = carried[t];
    if (t > 0) {
      const Carried& in = carried[t - 1];
      if (in.kick_pass.load(std::memory_order_acquire) != kick_pass) {
        const auto from = std::chrono::steady_clock::now();
        wait_for(in.kick_pass, kick_pass);
        if (t < m.phase_clocks.size())
          m.phase_clocks[t].carry_wait = std::chrono::duration<double>(std::chrono::steady_clock::now() - from).count();
      }
      out.sums = in.sums;
    } else {
      out.sums = Partial{};
    }
    // a is a block's first grain unless the thread has none (a == b, perhaps n).
    const std::size_t from = a / kBlock, to = a == b ? from : (b + kBlock - 1) / kBlock;
    add_blocks.template operator()<kKicks, kDrift>(out.sums, from, to);
    out.kick_pass.store(kick_pass, std::memory_order_release);
    if (t + 1 < threads) out.kick_pass.notify_one();
  };
  // The totals of a pass once every thread has done its blocks: `total` holds the blocks' sums
  // (all of them added in block order), the threads' partials are reduced here.
  auto finish = [&]<int kKicks, bool kDrift>(Partial total) {
    total.reference2_max = kDrift ? 0.0 : std::numeric_limits<double>::infinity();
    for (const Partial& p : partial) {
      total.reference2_max = std::max(total.reference2_max, p.reference2_max);
      if (!(p.speed2_max <= total.speed2_max)) total.speed2_max = p.speed2_max;
      total.check += p.check;
      total.dx_min = std::min(total.dx_min, p.dx_min), total.dx_max = std::max(total.dx_max, p.dx_max);
      total.dyz2_max = std::max(total.dyz2_max, p.dyz2_max);
      total.escaped |= p.escaped;
    }
    for (int kick = 0; kick < kKicks; ++kick) {
      m.dissipated.normal_damping -= 0.25 * dt * total.normal_work[kick];
      m.add_tangential_loss(-0.25 * dt * total.tangential_work[kick]);
    }
    return total;
  };
  auto totals = [&]<int kKicks, bool kDrift>() {
    Partial total;
    add_blocks.template operator()<kKicks, kDrift>(total, 0, blocks);
    return finish.template operator()<kKicks, kDrift>(total);
  };
  // The totals of a pass whose blocks' sums the threads carried (carry_blocks).
  auto carried_totals = [&]<int kKicks, bool kDrift>() {
    return finish.template operator()<kKicks, kDrift>(carried[threads - 1].sums);
  };
  auto pass = [&]<int kKicks, bool kDrift>() {
    for_threads([&](Partial& p, std::size_t a, std::size_t b) {
      advance_range.template operator()<kKicks, kDrift>(p, a, b);
    });
    return totals.template operator()<kKicks, kDrift>();
  };
  // A force evaluation that stops the run (an overlap beyond the limit, or a contact with dt
  // beyond its stability limit) must leave the state where the forces were computed: no kick.
  auto must_stop = [&](double deepest, std::size_t contacts) {
    return deepest > scene_.max_overlap_fraction ||
           (contacts > 0 && (dt > m.dt_limit_grain || dt > m.dt_limit_wall));
  };

  // Called only when dt is beyond a stability limit and some contact is open: stops the run at
  // the first contact of a kind whose limit dt exceeds (walls first, then pairs by index).
  auto check_stability_limit = [&] {
    auto fail = [&](const std::string& who, const char* kind, double limit) {
      std::ostringstream why;
      why << describe(step_, time()) << ": " << who << " are in contact with dt = " << dt
          << ", beyond the stability limit 2/omega = " << limit << " of a " << kind
          << " contact (velocity-Verlet is unstable there: the contact's outcome would be "
             "meaningless); use dt below "
          << kMaxDtOverCollisionTime << " t_c";
      throw SimulationError(why.str());
    };
    if (dt > m.dt_limit_wall) {
      static const char* kNames[kWallCount] = {"the base", "the side wall y = 0", "the side wall y = W"};
      for (std::size_t i = 0; i < n; ++i) {
        const double distance[kWallCount] = {g.z[i], g.y[i], scene_.width - g.y[i]};
        const bool present[kWallCount] = {scene_.base, scene_.side_walls, scene_.side_walls};
        for (int w = 0; w < kWallCount; ++w)
          if (present[w] && distance[w] < g.radius[i])
            fail("grain " + std::to_string(m.ids[i]) + " and " + kNames[w], "grain/wall", m.dt_limit_wall);
      }
    }
    if (dt > m.dt_limit_grain) {
      const auto offsets = m.neighbors.offsets();
      const auto partners = m.neighbors.partners();
      for (std::uint32_t i = 0; i < n; ++i)
        for (std::uint32_t k = offsets[i]; k < offsets[i + 1]; ++k) {
          const std::uint32_t j = partners[k];
          const double rx = nearest_image(g.x[i] - g.x[j], scene_.length);
          const double ry = g.y[i] - g.y[j], rz = g.z[i] - g.z[j];
          const double reach = g.radius[i] + g.radius[j];
          if (rx * rx + ry * ry + rz * rz < reach * reach)
            fail("grain " + std::to_string(m.ids[i]) + " and grain " + std::to_string(m.ids[j]), "grain/grain",
                 m.dt_limit_grain);
        }
    }
  };

  if (count == 0) return;
  const double min_radius = n ? *std::min_element(g.radius.begin(), g.radius.end()) : 1.0;  // D
  // Half kick and drift. Velocity-dependent forces below see these half-step velocities.
  middle = middle_of_positions();
  set_reference();
  Partial moved = pass.template operator()<1, true>();
  // The middle a drifting pass leaves (as middle_of_positions would find it after it).
  middle = middle_of(moved.dx_min, moved.dx_max);
  m.loads_are_weights = true;
  double rebuild_distance2 = 0.25 * m.neighbors.skin() * m.neighbors.skin();
  // The next list's skin (Scene::neighbor_skin_min), from how far grains have moved over the
  // list's life (`moved2`, the squared bound the rebuild test takes, D^2).
  auto next_skin = [&](double moved2) {
    const double largest = scene_.neighbor_skin, smallest = scene_.neighbor_skin_min;
    const std::uint64_t age = step_ - m.built_at_step;
    if (!scene_.skin_adapts() || age == 0) return largest;
    constexpr std::uint64_t kHorizonWithoutSort = 1000;  // steps
    // Half: two lists between reorderings. A dense bed's build costs about ten of its steps,
    // and what a smaller skin saves (listed pairs the force loop tests every step) is worth
    // more than one more build: half against 1.5 measured 1.056 on scene a (the list then at
    // neighbor_skin_min), 1.04 on its flowing state, 1.00 on the fast dilute flow
    // (docs/performance.md, twentieth session).
    constexpr double kMargin = 0.5;
    const std::uint64_t horizon = scene_.sort_interval > 0
                                      ? scene_.sort_interval - step_ % scene_.sort_interval
                                      : kHorizonWithoutSort;
    const double rate = std::sqrt(moved2) / static_cast<double>(age);  // D per step
    // Half the skin is what a grain may move before the list must be rebuilt.
    const double needed = 2 * kMargin * rate * static_cast<double>(horizon);
    return std::clamp(needed, smallest, largest);
  };
  auto build_list = [&](double moved2) {
    m.neighbors.set_skin(next_skin(moved2));
    m.neighbors.build(g);
    m.built_at_step = step_;
    rebuild_distance2 = 0.25 * m.neighbors.skin() * m.neighbors.skin();
  };
  // The step being taken (0 to count - 1) and what its force evaluation's kicks read: set on
  // the main thread, or in the force region by thread 0 while the others wait (end_and_begin).
  std::uint64_t s = 0;
  bool last = false, cannot_stop = false;
  auto begin_step = [&] {
    m.gravity_work += dt * gravity.dot(Vec3(moved.momentum_x, moved.momentum_y, moved.momentum_z));
    ++step_;
    if (moved.escaped) report_escape();
  };
  // The list stays valid while every grain is within half the skin of where a common
  // translation u along x would have taken it: then no pair's separation has changed by more
  // than the skin, and no grain's distance to a wall (normals along y and z) by more than half
  // of it. u is taken mid-way between the extreme x displacements, so a flow sliding down the
  // period as a block (fast, dilute flows move mostly so) rebuilds only for what it shears or
  // spreads. Each grain's squared distance from its build position moved by u is at most
  // (dx_max - dx_min)^2 / 4 + dyz2_max.
  // Displacements are taken to the nearest image: once u passes L/2 some grains wrap to -L/2
  // and the spread forces a build, so the bound never holds by accident.
  // Reordering falls on fixed steps, never on when the list happens to be rebuilt, so the
  // trajectory stays a function of the scene alone.
  auto moved2 = [&] {
    const double spread = n == 0 ? 0.0 : 0.5 * (moved.dx_max - moved.dx_min);
    return spread * spread + moved.dyz2_max;
  };
  auto sorts_now = [&] { return scene_.sort_interval > 0 && step_ % scene_.sort_interval == 0; };
  auto needs_list = [&] {
    // Either bound holds the list (each is a grain's largest displacement from where one common
    // translation took it): the one from each grain's own displacement holds it longer where
    // the grains with the extreme x displacements are not those that moved most across
    // (scene c's fast flow: 0.86 of the other at its builds; docs/performance.md, twenty-fifth
    // session). moved2 alone sets the next skin (next_skin), as it was tuned.
    return sorts_now() || std::min(moved2(), moved.reference2_max) > rebuild_distance2 ||
           m.neighbors.builds() == 0;
  };
  auto renew_list = [&] {
    if (sorts_now()) {
      const PairSprings springs = reorder_grains();
      build_list(moved2());
      carry_springs(springs.offsets, springs.partners, springs.x, springs.y, springs.z);
      m.neighbors.release_previous();
    } else if (needs_list()) {
      build_list(moved2());
      carry_contact_history();
      m.neighbors.release_previous();
    }
  };
  // The forces, then on each thread the closing half kick of its blocks (and the next step's
  // opening one and drift), unless the evaluation must stop the run. Whether it can is known
  // before it, most steps: no overlap (a fraction of the pair's reach, at least 2 R_min; a
  // wall's, of 2 R) has grown by more than dt (|u_i| + |u_j|) / (2 R_min) <= dt u_max / R_min
  // in the drift since the last evaluation, which had none deeper than deepest_overlap (a
  // pair that touched no one then had none). Then no thread waits for the others' deepest
  // overlaps before kicking: each kicks once its own grains' forces are done. (The margins
  // cover the rounding of the overlaps' fractions; a NaN speed fails the test.)
  auto prepare_forces = [&] {
    last = s + 1 == count;
    set_reference();
    const double overlap_growth = dt * std::sqrt(moved.speed2_max) / min_radius;
    cannot_stop = threads > 1 && dt <= m.dt_limit_grain && dt <= m.dt_limit_wall &&
                  (m.deepest_overlap + overlap_growth) * (1 + 1e-9) + 1e-12 <= scene_.max_overlap_fraction;
  };
  auto kick_after_forces = [&](unsigned t) {
    if (!cannot_stop) {
      double deepest = 0;
      std::size_t contacts = 0;
      for (const Impl::Sums& sums : m.sums) deepest = std::max(deepest, sums.deepest), contacts += sums.contacts;
      if (must_stop(deepest, contacts)) return;
    }
    const std::size_t a = share_begin(t, true), b = std::max(a, share_begin(t + 1, true));
    if (last) {
      advance_range.template operator()<1, false>(partial[t], a, b);
      carry_blocks.template operator()<1, false>(t, a, b, s + 1);
    } else {
      advance_range.template operator()<2, true>(partial[t], a, b);
      carry_blocks.template operator()<2, true>(t, a, b, s + 1);
    }
  };
  // After the evaluation and its kicks: the checks, and the pass's totals.
  auto end_step = [&] {
    // Never seen; were it to happen, the run ends as failed (run() keeps what it sampled), not
    // with an exception nothing catches.
    if (cannot_stop && must_stop(m.deepest_overlap, m.contacts))
      throw SimulationError(describe(step_, time()) + ": the grains were kicked on a bound of the overlaps' growth "
                            "that failed (deepest overlap " + std::to_string(m.deepest_overlap) +
                            " of the reach, limit " + std::to_string(scene_.max_overlap_fraction) +
                            "): an engine defect, please report it");
    if (m.deepest_overlap > scene_.max_overlap_fraction) report_deep_overlap();
    if (m.contacts > 0 && (dt > m.dt_limit_grain || dt > m.dt_limit_wall)) check_stability_limit();
    // Non-finite forces show up in the kick's velocities, in the step that produced them.
    // (Only an evaluation with barriers can kick nothing, so only the main thread forks here.)
    if (must_stop(m.deepest_overlap, m.contacts))  // dt beyond a limit no open contact has
      moved = last ? pass.template operator()<1, false>() : pass.template operator()<2, true>();
    else
      moved = last ? carried_totals.template operator()<1, false>() : carried_totals.template operator()<2, true>();
    if (!last) middle = middle_of(moved.dx_min, moved.dx_max);
    m.loads_are_weights = !last;  // the kicks of a pass that drifts left the weights
    if (!std::isfinite(moved.check)) report_escape();
  };
  // On thread 0 in the force region, once every thread has kicked (evaluations without
  // barriers): ends the step, and begins the next there unless it is the last, needs a new list
  // (its builds fork their own regions) or barriers. Then the main thread goes on from there.
  bool begun = false;  // step s begun by end_and_begin
  auto end_and_begin = [&] {
    end_step();
    if (++s == count) return false;
    begin_step();
    begun = true;
    if (needs_list()) return false;
    prepare_forces();
    return cannot_stop;
  };
  while (s < count) {
    if (!begun) begin_step();
    begun = false;
    renew_list();
    prepare_forces();
    const bool with_barriers = !cannot_stop;  // (end_and_begin sets it for the next step)
    compute_forces(/*advance=*/true, kick_after_forces, /*after_every_thread=*/with_barriers, end_and_begin);
    if (with_barriers) {  // or one thread: end_and_begin was not called
      end_step();
      ++s;
    }
  }
}

void Simulation::report_escape() const {
  const GrainArrays& g = grains_;
  const std::vector<std::uint32_t>& ids = impl_->ids;
  auto fault = [&](std::size_t i) -> const char* {
    if (!std::isfinite(g.x[i] + g.y[i] + g.z[i] + g.vx[i] + g.vy[i] + g.vz[i] + g.wx[i] +
                       g.wy[i] + g.wz[i]))
      return "non-finite position, velocity or spin (the run blew up; check dt against the "
             "collision time)";
    if (!(g.x[i] >= 0 && g.x[i] < scene_.length)) return "moved more than the period L in one step";
    if (scene_.base && g.z[i] < 0) return "went through the base";
    if (scene_.side_walls && (g.y[i] < 0 || g.y[i] > scene_.width)) return "went through a side wall";
    return nullptr;
  };
  // The faulty grain of lowest start-state index, whatever the memory order.
  std::size_t worst = g.size();
  for (std::size_t i = 0; i < g.size(); ++i)
    if (fault(i) && (worst == g.size() || ids[i] < ids[worst])) worst = i;
  if (worst < g.size()) {
    const std::size_t i = worst;
    std::ostringstream why;
    why << describe(step_, time()) << ": grain " << ids[i] << " at (" << g.x[i] << ", " << g.y[i]
        << ", " << g.z[i] << ") with velocity (" << g.vx[i] << ", " << g.vy[i] << ", " << g.vz[i]
        << "): ";
    throw SimulationError(why.str() + fault(i));
  }
  // Only reached if the sums overflowed without any single value being non-finite.
  throw SimulationError(describe(step_, time()) + ": velocities overflow (the run blew up)");
}

void Simulation::report_deep_overlap() const {
  const Impl& m = *impl_;
  std::ostringstream why;
  why << describe(step_, time()) << ": overlap of grain " << m.ids[m.deepest_i];
  if (m.deepest_j > UINT32_MAX - kWallCount) {
    static const char* kNames[kWallCount] = {"the base", "the side wall y = 0", "the side wall y = W"};
    why << " with " << kNames[UINT32_MAX - m.deepest_j];
  } else {
    why << " and grain " << m.ids[m.deepest_j];
  }
  why << " is " << m.deepest_overlap << " of a diameter, beyond the limit "
      << scene_.max_overlap_fraction << " (impact too fast for the stiffness, or dt too large)";
  throw SimulationError(why.str());
}

EnergyAudit Simulation::energy() const {
  const GrainArrays& g = grains_;
  EnergyAudit e;
  for (std::size_t i = 0; i < g.size(); ++i) {
    e.kinetic_translational +=
        0.5 * g.mass[i] * (g.vx[i] * g.vx[i] + g.vy[i] * g.vy[i] + g.vz[i] * g.vz[i]);
    e.kinetic_rotational +=
        0.5 / g.inv_inertia[i] * (g.wx[i] * g.wx[i] + g.wy[i] * g.wy[i] + g.wz[i] * g.wz[i]);
  }
  const Impl& m = *impl_;
  e.elastic = m.elastic;
  e.gravity_work = m.gravity_work;
  e.dissipated_normal_damping = m.dissipated.normal_damping;
  e.dissipated_tangential_damping = m.dissipated.tangential_damping;
  e.dissipated_sliding = m.tangential_losses - m.dissipated.tangential_damping;
  const double mechanical = e.kinetic_translational + e.kinetic_rotational + e.elastic;
  e.residual = e.gravity_work - (mechanical - m.initial_mechanical) -
               (e.dissipated_normal_damping + e.dissipated_tangential_damping + e.dissipated_sliding);
  if (!scene_.energy_audit) {
    const double unmeasured = std::numeric_limits<double>::quiet_NaN();
    e.dissipated_normal_damping = e.dissipated_tangential_damping = e.dissipated_sliding = unmeasured;
    e.residual = unmeasured;
  }
  return e;
}

Sample Simulation::sample() const {
  const GrainArrays& g = grains_;
  Sample s;
  s.step = step_;
  s.time = time();
  s.end_time = static_cast<double>(total_steps()) * scene_.dt;
  Vec3 sum = Vec3::Zero();
  for (std::size_t i = 0; i < g.size(); ++i) sum += Vec3(g.vx[i], g.vy[i], g.vz[i]);
  if (g.size()) s.mean_velocity = sum / static_cast<double>(g.size());
  s.energy = energy();
  s.kinetic_energy = s.energy.kinetic_translational + s.energy.kinetic_rotational;
  return s;
}

std::vector<GrainInit> Simulation::grain_states() const {
  const GrainArrays& g = grains_;
  std::vector<GrainInit> out(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    GrainInit& o = out[impl_->ids[i]];
    o.position = Vec3(g.x[i], g.y[i], g.z[i]);
    o.velocity = Vec3(g.vx[i], g.vy[i], g.vz[i]);
    o.spin = Vec3(g.wx[i], g.wy[i], g.wz[i]);
    o.diameter = 2 * g.radius[i];
  }
  return out;
}

// Empty unless the sample's energy balance is off by more than the scene allows (see
// Scene::max_energy_residual_fraction): then why, for the run's failure message.
std::string Simulation::energy_balance_fault(const Sample& s) const {
  if (!scene_.energy_audit || scene_.max_energy_residual_fraction <= 0) return {};
  const EnergyAudit& e = s.energy;
  const double moved = std::abs(e.gravity_work) + std::abs(e.dissipated_normal_damping) +
                       std::abs(e.dissipated_tangential_damping) +
                       std::abs(e.dissipated_sliding) + e.kinetic_translational +
                       e.kinetic_rotational + std::abs(e.elastic);
  const double budget = std::max(moved, 1e-3 * static_cast<double>(grains_.size()));
  const double ratio = std::abs(e.residual) / budget;
  if (!(ratio > scene_.max_energy_residual_fraction)) return {};
  std::ostringstream m;
  m << describe(s.step, s.time) << ": the energy balance is off by " << e.residual
    << " mgD, " << ratio << " of the " << budget << " mgD that moved (limit "
    << scene_.max_energy_residual_fraction << "): dt = " << scene_.dt
    << " is too large for this packing (shortest collision time t_c = "
    << shortest_collision_time(scene_) << "); lower run.dt";
  return m.str();
}

RunOutcome Simulation::run(std::span<Observer* const> observers, std::stop_token stop,
                           CheckpointSink* sink, std::uint64_t checkpoint_every_steps) {
  using Clock = std::chrono::steady_clock;
  const std::uint64_t total = total_steps();
  const std::uint64_t per_sample = steps_per_sample();
  // Cancellation is checked at least this often, whatever the sampling interval.
  constexpr std::uint64_t kMaxChunk = 1000;
  // Periodic checkpoints fall on sampling steps, after the sample: a checkpoint then never
  // holds a state whose samples are not all with the observers.
  const std::uint64_t checkpoint_every =
      sink && checkpoint_every_steps > 0
          ? (checkpoint_every_steps + per_sample - 1) / per_sample * per_sample
          : 0;
  // The step of the last checkpoint written (or resumed from), not to write the same twice.
  std::uint64_t checkpointed_at = resumed_ ? step_ : UINT64_MAX;
  auto write_checkpoint = [&] {
    if (checkpointed_at == step_) return;
    checkpointed_at = step_;
    for (Observer* o : observers) o->on_checkpoint(*this);
    try {
      SimulationState state = checkpoint();
      for (const Observer* o : observers) o->save_state(state.observers);
      sink->write(state);
    } catch (...) {
      // Sinks keep their own errors (checkpoint.hpp); a failed checkpoint does not end a run.
    }
  };
  RunOutcome outcome;
  {
    const Sample first = sample();
    for (Observer* o : observers) {
      if (resumed_) o->on_resume(*this, first);
      else o->on_start(*this, first);
    }
  }
  auto last_time = Clock::now();
  std::uint64_t last_step = step_;
  while (step_ < total) {
    if (stop.stop_requested()) {
      outcome.end = RunEnd::kCancelled;
      outcome.message = "cancelled at " + describe(step_, time());
      // The state the run stopped in, so that a server shutting down loses nothing.
      if (sink) write_checkpoint();
      break;
    }
    const std::uint64_t to_sample = per_sample - step_ % per_sample;
    const std::uint64_t chunk = std::min({to_sample, total - step_, kMaxChunk});
    try {
      step(chunk);
    } catch (const SimulationError& e) {
      outcome.end = RunEnd::kFailed;
      outcome.message = e.what();
      break;
    }
    if (step_ % per_sample == 0 || step_ == total) {
      Sample s = sample();
      const auto now = Clock::now();
      const double seconds = std::chrono::duration<double>(now - last_time).count();
      s.steps_per_second = seconds > 0 ? static_cast<double>(step_ - last_step) / seconds : 0;
      last_time = now;
      last_step = step_;
      for (Observer* o : observers) o->on_sample(*this, s);
      if (std::string why = energy_balance_fault(s); !why.empty()) {
        outcome.end = RunEnd::kFailed;
        outcome.message = std::move(why);
        break;
      }
      if (const std::optional<RunOutcome> end = requested_end(observers)) {
        outcome = *end;  // an observer ends the run (stop = until_steady)
        break;
      }
    }
    if (checkpoint_every && step_ % checkpoint_every == 0 && step_ < total) write_checkpoint();
  }
  for (Observer* o : observers) o->on_finish(*this, outcome);
  return outcome;
}

// --- Checkpoints (dem/checkpoint.hpp) -----------------------------------------------------

namespace {

// Between the grains' columns (PageIsolatedVector) and a checkpoint's vectors.
template <typename To, typename From>
void copy_values(To& to, const From& from) {
  to.assign(from.begin(), from.end());
}

// The checkpoint's per-grain vectors of Impl::loads, in LoadLayout's order for the audit or
// not; by default all of them.
template <typename State>
auto load_slots(State& s, bool audit = true) {
  using Slot = decltype(&s.fx);
  std::vector<Slot> slots = {&s.fx, &s.fy, &s.fz};
  if (audit)
    slots.insert(slots.end(), {&s.dissipative_normal_x, &s.dissipative_normal_y,
                               &s.dissipative_normal_z, &s.tangential_x, &s.tangential_y,
                               &s.tangential_z});
  slots.insert(slots.end(), {&s.tx, &s.ty, &s.tz});
  return slots;
}

// The scene the resumed simulation is first built from: the checkpoint's grains as its start
// state (no random packing is drawn), after checking the checkpoint is of `scene` and whole.
Scene resume_scene(const Scene& scene, const SimulationState& s) {
  if (s.format_version != SimulationState::kFormatVersion)
    throw SimulationError("checkpoint format version " + std::to_string(s.format_version) +
                          ", this engine reads version " +
                          std::to_string(SimulationState::kFormatVersion));
  if (const std::string why = fingerprint_mismatch(s.scene, scene); !why.empty())
    throw SimulationError("checkpoint does not fit this scene: " + why);
  const std::size_t n = s.x.size();
  if (n != s.scene.grain_count)
    throw SimulationError("checkpoint holds " + std::to_string(n) + " grains, its scene " +
                          std::to_string(s.scene.grain_count));
  const auto check = [](const char* name, std::size_t size, std::size_t expected) {
    if (size != expected)
      throw SimulationError(std::string("checkpoint: ") + name + " has " + std::to_string(size) +
                            " values, expected " + std::to_string(expected));
  };
#define DEM_CHECK_SIZE(field, expected) check(#field, s.field.size(), expected)
  DEM_CHECK_SIZE(y, n), DEM_CHECK_SIZE(z, n), DEM_CHECK_SIZE(vx, n), DEM_CHECK_SIZE(vy, n);
  DEM_CHECK_SIZE(vz, n), DEM_CHECK_SIZE(wx, n), DEM_CHECK_SIZE(wy, n), DEM_CHECK_SIZE(wz, n);
  DEM_CHECK_SIZE(diameter, n), DEM_CHECK_SIZE(fx, n), DEM_CHECK_SIZE(fy, n);
  DEM_CHECK_SIZE(fz, n), DEM_CHECK_SIZE(tx, n), DEM_CHECK_SIZE(ty, n), DEM_CHECK_SIZE(tz, n);
  DEM_CHECK_SIZE(dissipative_normal_x, n), DEM_CHECK_SIZE(dissipative_normal_y, n);
  DEM_CHECK_SIZE(dissipative_normal_z, n), DEM_CHECK_SIZE(tangential_x, n);
  DEM_CHECK_SIZE(tangential_y, n), DEM_CHECK_SIZE(tangential_z, n);
  DEM_CHECK_SIZE(x_at_build, n), DEM_CHECK_SIZE(y_at_build, n), DEM_CHECK_SIZE(z_at_build, n);
  const std::size_t springs = s.spring_i.size();
  DEM_CHECK_SIZE(spring_j, springs), DEM_CHECK_SIZE(spring_x, springs);
  DEM_CHECK_SIZE(spring_y, springs), DEM_CHECK_SIZE(spring_z, springs);
  DEM_CHECK_SIZE(wall_spring_x, n * kWallCount), DEM_CHECK_SIZE(wall_spring_y, n * kWallCount);
  DEM_CHECK_SIZE(wall_spring_z, n * kWallCount);
#undef DEM_CHECK_SIZE
  Scene start = scene;
  start.initial_grains.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    GrainInit& g = start.initial_grains[i];
    g.position = Vec3(s.x[i], s.y[i], s.z[i]);
    g.velocity = Vec3(s.vx[i], s.vy[i], s.vz[i]);
    g.spin = Vec3(s.wx[i], s.wy[i], s.wz[i]);
    g.diameter = s.diameter[i];
    if (!g.position.allFinite() || !g.velocity.allFinite() || !g.spin.allFinite() ||
        !(g.diameter > 0) || !std::isfinite(g.diameter))
      throw SimulationError("checkpoint: grain " + std::to_string(i) +
                            " has a non-finite position, velocity or spin, or a bad diameter");
  }
  return start;
}

}  // namespace

// Built as a run from the checkpoint's grains (masses, coefficients, the neighbour list's
// geometry as in the run that saved it), then the saved state is put over it.
Simulation::Simulation(Scene scene, const SimulationState& resume_from)
    : Simulation(resume_scene(scene, resume_from)) {
  scene_ = std::move(scene);
  restore(resume_from);
  resumed_observer_data_ = resume_from.observers;
  resumed_ = true;
}

SimulationState Simulation::checkpoint() const {
  const GrainArrays& g = grains_;
  const Impl& m = *impl_;
  const std::size_t n = g.size();
  SimulationState s;
  s.scene = scene_fingerprint(scene_);
  s.step = step_;
  s.threads = scene_.threads;
  copy_values(s.x, g.x), copy_values(s.y, g.y), copy_values(s.z, g.z);
  copy_values(s.vx, g.vx), copy_values(s.vy, g.vy), copy_values(s.vz, g.vz);
  copy_values(s.wx, g.wx), copy_values(s.wy, g.wy), copy_values(s.wz, g.wz);
  s.grain_id = m.ids;
  s.diameter.resize(n);
  for (std::size_t i = 0; i < n; ++i) s.diameter[i] = 2 * g.radius[i];  // exact: radius = d / 2
  // Without the audit the dissipative and tangential sums are not kept: zeros.
  for (std::vector<double>* v : load_slots(s)) v->assign(n, 0.0);
  const auto slots = load_slots(s, scene_.energy_audit);
  for (std::size_t c = 0; c < slots.size(); ++c)
    for (std::size_t i = 0; i < n; ++i) (*slots[c])[i] = m.loads[i * m.stride + c];
  const auto xb = m.neighbors.x_at_build(), yb = m.neighbors.y_at_build(),
             zb = m.neighbors.z_at_build();
  s.x_at_build.assign(xb.begin(), xb.end());
  s.y_at_build.assign(yb.begin(), yb.end());
  s.z_at_build.assign(zb.begin(), zb.end());
  s.neighbor_builds = m.neighbors.builds();
  s.neighbor_skin = m.neighbors.skin();
  s.neighbor_built_at = m.built_at_step;
  const auto offsets = m.neighbors.offsets();
  const auto partners = m.neighbors.partners();
  s.neighbor_pairs = partners.size();
  for (std::uint32_t i = 0; i < n; ++i)
    for (std::uint32_t k = offsets[i]; k < offsets[i + 1]; ++k) {
      const Vec3 xi(m.spring_x[k], m.spring_y[k], m.spring_z[k]);
      if (is_positive_zero(xi)) continue;
      s.spring_i.push_back(i);
      s.spring_j.push_back(partners[k]);
      s.spring_x.push_back(xi.x());
      s.spring_y.push_back(xi.y());
      s.spring_z.push_back(xi.z());
    }
  s.wall_spring_x.resize(n * kWallCount);
  s.wall_spring_y.resize(n * kWallCount);
  s.wall_spring_z.resize(n * kWallCount);
  for (std::size_t k = 0; k < n * kWallCount; ++k) {
    s.wall_spring_x[k] = m.wall_springs[k].x();
    s.wall_spring_y[k] = m.wall_springs[k].y();
    s.wall_spring_z[k] = m.wall_springs[k].z();
  }
  s.gravity_work = m.gravity_work;
  s.elastic = m.elastic;
  s.spring_energy = m.spring_energy;
  s.tangential_losses = m.tangential_losses;
  s.dissipated_normal_damping = m.dissipated.normal_damping;
  s.dissipated_tangential_damping = m.dissipated.tangential_damping;
  s.dissipated_sliding = m.dissipated.sliding;
  s.initial_mechanical = m.initial_mechanical;
  s.contacts = m.contacts;
  return s;
}

void Simulation::restore(const SimulationState& s) {
  GrainArrays& g = grains_;
  Impl& m = *impl_;
  const FullTeams teams(m.threads);
  if (!teams.why_not().empty()) throw std::invalid_argument(teams.why_not());
  const std::size_t n = g.size();  // = s.grain_count(), checked by resume_scene()
  // The constructor built the grains from the checkpoint's, in its order, then reordered them
  // by cell (run.sort_interval): its place k holds the checkpoint's grain ids[k]. The state
  // below goes in in the checkpoint's order, so the grains' own constants (from their
  // diameters) must go back to that order first, or unequal grains swap sizes.
  {
    PageIsolatedVector<double> in_checkpoint_order(n);
    for (auto* v : {&g.radius, &g.mass, &g.inv_mass, &g.inv_inertia}) {
      for (std::size_t k = 0; k < n; ++k) in_checkpoint_order[m.ids[k]] = (*v)[k];
      v->swap(in_checkpoint_order);
    }
  }
  copy_values(g.x, s.x), copy_values(g.y, s.y), copy_values(g.z, s.z);
  copy_values(g.vx, s.vx), copy_values(g.vy, s.vy), copy_values(g.vz, s.vz);
  copy_values(g.wx, s.wx), copy_values(g.wy, s.wy), copy_values(g.wz, s.wz);
  const auto slots = load_slots(s, scene_.energy_audit);
  for (std::size_t c = 0; c < slots.size(); ++c)
    for (std::size_t i = 0; i < n; ++i) m.loads[i * m.stride + c] = (*slots[c])[i];
  m.loads_are_weights = false;  // the forces the saved run kicks with next
  m.mark_touched = m.mark_touched_next = false;  // the groups' marks are not saved

  // The list of the run that saved the state, rebuilt from the positions it was built from.
  GrainArrays at_build = g;
  copy_values(at_build.x, s.x_at_build), copy_values(at_build.y, s.y_at_build);
  copy_values(at_build.z, s.z_at_build);
  if (s.neighbor_skin != 0) {
    if (!(s.neighbor_skin > 0 && s.neighbor_skin <= scene_.neighbor_skin))
      throw SimulationError("checkpoint: neighbour skin " + std::to_string(s.neighbor_skin) +
                            " D, outside (0, run.neighbor_skin = " +
                            std::to_string(scene_.neighbor_skin) + "]");
    m.neighbors.set_skin(s.neighbor_skin);
  }
  m.neighbors.restore(at_build, s.neighbor_builds);
  m.built_at_step = std::min(s.neighbor_built_at, s.step);
  // The force loop's thread partition is keyed on the build count and was made for the list
  // the constructor built: redo it for this one (builds() >= 1 here, never 0).
  m.partitioned_build = 0;
  const auto offsets = m.neighbors.offsets();
  const auto partners = m.neighbors.partners();
  if (partners.size() != s.neighbor_pairs)
    throw SimulationError("checkpoint: the neighbour list rebuilt from it has " +
                          std::to_string(partners.size()) + " pairs, the saved one had " +
                          std::to_string(s.neighbor_pairs) +
                          " (a checkpoint of another engine version?)");
  for (auto* v : {&m.spring_x, &m.spring_y, &m.spring_z}) v->assign(partners.size(), 0.0);
  for (std::size_t p = 0; p < s.spring_i.size(); ++p) {
    const std::uint32_t i = s.spring_i[p], j = s.spring_j[p];
    const auto row_begin = partners.begin() + (i < n ? offsets[i] : 0);
    const auto row_end = partners.begin() + (i < n ? offsets[i + 1] : 0);
    const auto it = std::lower_bound(row_begin, row_end, j);
    if (it == row_end || *it != j)
      throw SimulationError("checkpoint: spring of grains " + std::to_string(i) + " and " +
                            std::to_string(j) + ", a pair not in the neighbour list");
    const auto k = static_cast<std::size_t>(it - partners.begin());
    m.spring_x[k] = s.spring_x[p], m.spring_y[k] = s.spring_y[p], m.spring_z[k] = s.spring_z[p];
  }
  m.hold_all_springs();
  for (std::size_t k = 0; k < n * kWallCount; ++k)
    m.wall_springs[k] = Vec3(s.wall_spring_x[k], s.wall_spring_y[k], s.wall_spring_z[k]);
  if (s.grain_id.empty()) {
    std::iota(m.ids.begin(), m.ids.end(), 0u);
  } else {
    std::vector<bool> seen(n, false);
    for (std::size_t k = 0; k < s.grain_id.size(); ++k) {
      const std::uint32_t id = s.grain_id[k];
      if (s.grain_id.size() != n || id >= n || seen[id])
        throw SimulationError("checkpoint: grains/id is not a permutation of the " +
                              std::to_string(n) + " grains (place " + std::to_string(k) + ")");
      seen[id] = true;
    }
    m.ids = s.grain_id;
  }
  m.index_places();

  m.gravity_work = s.gravity_work;
  m.elastic = s.elastic;
  m.spring_energy = s.spring_energy;
  m.tangential_losses = s.tangential_losses;
  m.dissipated.normal_damping = s.dissipated_normal_damping;
  m.dissipated.tangential_damping = s.dissipated_tangential_damping;
  m.dissipated.sliding = s.dissipated_sliding;
  m.initial_mechanical = s.initial_mechanical;
  m.contacts = s.contacts;
  m.deepest_overlap = 0;  // only read right after a force evaluation
  step_ = s.step;
}

}  // namespace dem
