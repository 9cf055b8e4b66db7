// dem-bench: engine throughput on a case (issue 4). Loads a case file, optionally a start state
// from a positions file, runs a number of steps on a number of threads with Simulation::step
// (no observers: a benchmark measures the step loop, not the sinks), and prints grains x steps
// per second, neighbour-list rebuilds, mean contacts per grain and peak memory.
//
// A second mode, --write-settled FILE, makes the settled bed the benchmark scenes start from:
// the case's grains fall from the loose random layer at inclination 0 until the kinetic energy
// per grain is small, and the state (velocities and spins zeroed: "a bed at rest") is written.
#include <sys/resource.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "dem/build_info.hpp"
#include "dem/service/case.hpp"
#include "dem/simulation.hpp"
#include "dem/state_io.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

#ifndef DEM_BENCH_SIMD
#define DEM_BENCH_SIMD "unknown"
#endif

namespace {

constexpr int kUsage = 64, kDataError = 65, kNoInput = 66, kInternal = 70, kCantCreate = 73;

void usage() {
  std::cerr <<
      "usage: dem-bench CASE [--positions FILE] [--steps N] [--threads T] [--dt DT] [--json]\n"
      "                      [--write-final FILE]\n"
      "       dem-bench CASE --write-settled FILE [--settle-time T] [--settle-ke K] [--dt DT]\n"
      "  CASE               case file (TOML or JSON)\n"
      "  --positions FILE   start state (x y z [vx vy vz [wx wy wz [d]]] a line)\n"
      "  --steps N          steps to time (default 1000)\n"
      "  --warmup N         steps run before timing (default 0)\n"
      "  --threads T        engine threads (default: the case's)\n"
      "  --dt DT            time step override, sqrt(D/g)\n"
      "  --json             one JSON object instead of text\n"
      "  --write-final F    write the state at the end to F (full precision: compare with cmp)\n"
      "  --write-settled F  settle the case at inclination 0 and write the bed to F\n"
      "  --settle-time T    longest settling time, sqrt(D/g) (default 40)\n"
      "  --settle-ke K      stop once the kinetic energy per grain is below K, mgD (default 1e-5)\n";
}

std::uint64_t peak_rss_bytes() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<std::uint64_t>(u.ru_maxrss) * 1024;  // Linux reports kilobytes
}

// User + system time of the process, s.
double cpu_seconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double kinetic_energy_per_grain(const dem::Simulation& sim) {
  const dem::Sample s = sim.sample();
  return s.kinetic_energy / static_cast<double>(std::max<std::size_t>(1, sim.grain_count()));
}

// The middle of a few timings (the upper one of an even count): one slow round, the host's
// doing, does not move it.
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The host's share of the calling thread's core (the first thread's CPU), from two timings of
// fixed arithmetic there, ns a step (median of five rounds, about 6 ms in all): `throughput`,
// a step of twelve independent chains of vector multiplies and adds (more than the core's
// floating-point pipes take at once); `latency`, a step of one chain of dependent scalar ones.
// These hosts give the core's throughput to something else in phases that come and go within
// a minute: then the first runs up to 1.25x slower and the second not at all, and this
// engine's step, which is bound by its throughput, up to 1.5x slower, LAMMPS' about 1.1x
// (docs/performance.md, twenty-fourth session). So each run is quoted with the phase it ran in.
struct CoreProbe {
  double throughput_ns = 0, latency_ns = 0;
};
CoreProbe core_probe() {
  // Two-lane vectors: one register on every x86-64 level, so the same probe whatever the build.
  typedef double Lanes2 __attribute__((vector_size(16)));
  constexpr int kRounds = 5, kChains = 12;
  constexpr long kThroughputSteps = 200000, kLatencySteps = 300000;
  std::vector<double> throughput, latency;
  double sink = 0;
  // Keeps a value in a register and its arithmetic as written (no folding of the loop).
  auto opaque = [](auto& v) {
#if defined(__x86_64__)
    asm volatile("" : "+x"(v));
#elif defined(__aarch64__)
    asm volatile("" : "+w"(v));
#else
    asm volatile("" : : "r"(&v) : "memory");
#endif
  };
  for (int r = 0; r < kRounds; ++r) {
    Lanes2 m = Lanes2{} + 0.9999999999, a = Lanes2{} + 1e-10;
    opaque(m), opaque(a);
    // The chains as separate values, each in a register of its own (an array would live in
    // memory, and its stores and loads would set the pace).
    auto chains = [&]<std::size_t... c>(std::index_sequence<c...>) {
      Lanes2 chain[] = {(Lanes2{} + (1.0 + 1e-9 * c))...};
      auto [c0, c1, c2, c3, c4, c5, c6, c7, c8, c9, c10, c11] = chain;
      const auto start = std::chrono::steady_clock::now();
      for (long k = 0; k < kThroughputSteps; ++k) {
        auto step = [&](Lanes2& v) { v = v * m + a, opaque(v); };
        step(c0), step(c1), step(c2), step(c3), step(c4), step(c5);
        step(c6), step(c7), step(c8), step(c9), step(c10), step(c11);
      }
      const double took = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - start).count();
      sink += (c0 + c1 + c2 + c3 + c4 + c5 + c6 + c7 + c8 + c9 + c10 + c11)[0];
      return took;
    };
    throughput.push_back(chains(std::make_index_sequence<kChains>{}) / kThroughputSteps);
    double x = 1.0 + 1e-9 * r, xm = 0.9999999999, xa = 1e-10;
    opaque(xm), opaque(xa);
    const auto start = std::chrono::steady_clock::now();
    for (long k = 0; k < kLatencySteps; ++k) x = x * xm + xa, opaque(x);
    latency.push_back(std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - start).count() /
                      kLatencySteps);
    sink += x;
  }
  opaque(sink);
  return {median(throughput), median(latency)};
}

// The round trip of a cache line between the engine's first two threads, ns (median of a few
// rounds; 0 with one thread or without OpenMP): the same OpenMP threads, so the same CPUs
// under OMP_PROC_BIND. Two threads' speed hangs on it: these hosts place the two CPUs near
// each other (about 115 ns seen) or far apart (about 450 ns), and move them within minutes
// (docs/performance.md, twenty-second session), so each run is quoted with the placement it
// ran in.
double core_round_trip_ns(unsigned threads) {
#ifdef _OPENMP
  if (threads < 2) return 0;
  // Each round at most 20,000 trips or 20 ms: two threads on one CPU (or a busy one) trade
  // time slices, not lines, and must not hold the run up for minutes.
  constexpr int kRounds = 5;
  constexpr std::uint64_t kTrips = 20000, kStop = ~std::uint64_t{0};
  constexpr auto kBudget = std::chrono::milliseconds(20);
  alignas(64) std::atomic<std::uint64_t> ball{0};
  std::vector<double> rounds;
#pragma omp parallel num_threads(2)
  {
    const bool serves = omp_get_thread_num() == 0;
    // A team of one (OMP_THREAD_LIMIT=1, say) would wait for an answer forever.
    const int rounds_run = omp_get_num_threads() == 2 ? kRounds : 0;
    for (int r = 0; r < rounds_run; ++r) {
#pragma omp barrier
      if (serves) {  // sends the odd counts; thread 1 answers each with the next
        const auto start = std::chrono::steady_clock::now();
        std::uint64_t trips = 0;
        for (; trips < kTrips; ++trips) {
          ball.store(2 * trips + 1, std::memory_order_release);
          while (ball.load(std::memory_order_acquire) != 2 * trips + 2) {
          }
          if (trips % 16 == 15 && std::chrono::steady_clock::now() - start > kBudget) {
            ++trips;
            break;
          }
        }
        const std::chrono::duration<double, std::nano> took = std::chrono::steady_clock::now() - start;
        rounds.push_back(took.count() / static_cast<double>(trips));
        ball.store(kStop, std::memory_order_release);
      } else {
        for (std::uint64_t v; (v = ball.load(std::memory_order_acquire)) != kStop;)
          if (v % 2 == 1) ball.store(v + 1, std::memory_order_release);
      }
#pragma omp barrier
      if (serves) ball.store(0, std::memory_order_relaxed);
    }
  }
  return rounds.empty() ? 0 : median(rounds);
#else
  (void)threads;
  return 0;
#endif
}

std::string json_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') out += '\\';
    out += c;
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::string case_path, positions, settled_path, final_path;
  std::uint64_t steps = 1000, warmup = 0;
  unsigned threads = 0;
  double dt = 0, settle_time = 40, settle_ke = 1e-5;
  bool json = false;
  std::string command;
  for (int a = 0; a < argc; ++a) command += (a ? " " : "") + std::string(argv[a]);
  for (int a = 1; a < argc; ++a) {
    const std::string arg = argv[a];
    auto value = [&]() -> std::string {
      if (a + 1 >= argc) {
        std::cerr << "dem-bench: " << arg << " needs a value\n";
        std::exit(kUsage);
      }
      return argv[++a];
    };
    try {
      if (arg == "--positions") positions = value();
      else if (arg == "--steps") steps = std::stoull(value());
      else if (arg == "--warmup") warmup = std::stoull(value());
      else if (arg == "--threads") threads = static_cast<unsigned>(std::stoul(value()));
      else if (arg == "--dt") dt = std::stod(value());
      else if (arg == "--json") json = true;
      else if (arg == "--write-settled") settled_path = value();
      else if (arg == "--write-final") final_path = value();
      else if (arg == "--settle-time") settle_time = std::stod(value());
      else if (arg == "--settle-ke") settle_ke = std::stod(value());
      else if (arg == "-h" || arg == "--help") { usage(); return 0; }
      else if (!arg.empty() && arg[0] == '-') { usage(); return kUsage; }
      else if (case_path.empty()) case_path = arg;
      else { usage(); return kUsage; }
    } catch (const std::exception&) {
      std::cerr << "dem-bench: bad value for " << arg << "\n";
      return kUsage;
    }
  }
  if (case_path.empty()) { usage(); return kUsage; }

  dem::Scene scene;
  try {
    const dem::v1::Case c = dem::service::load_case_file(case_path);
    scene = dem::service::scene_from_case(c);
    if (!positions.empty()) {
      // The start state replaces the loose packing; the case's holdup only named the scene.
      scene.initial_grains = dem::read_grain_states_file(positions);
      scene.grain_count = scene.initial_grains.size();
    }
  } catch (const dem::service::CaseFileMissing& e) {
    std::cerr << "dem-bench: " << e.what() << "\n";
    return kNoInput;
  } catch (const std::exception& e) {
    std::cerr << "dem-bench: " << e.what() << "\n";
    return kDataError;
  }
  if (threads > 0) scene.threads = threads;
  if (!scene.thread_shares.empty() && scene.thread_shares.size() != scene.threads) {
    std::cerr << "dem-bench: --threads " << scene.threads << ", but the case's run.thread_shares gives "
              << scene.thread_shares.size() << " values: give as many threads, or a case without them\n";
    return kUsage;
  }
  if (dt > 0) scene.dt = dt;

  try {
    if (!settled_path.empty()) {
      // Settling: horizontal, so the bed is the same for every inclination it is tilted to.
      scene.inclination = 0;
      dem::Simulation sim(scene);
      const std::uint64_t chunk = std::max<std::uint64_t>(1, std::llround(0.5 / scene.dt));
      double ke = kinetic_energy_per_grain(sim);
      // At least the fall from the top of the loose layer: the layer is still moving before it.
      while (sim.time() < settle_time && (sim.time() < 2.0 || ke > settle_ke)) {
        sim.step(chunk);
        ke = kinetic_energy_per_grain(sim);
        std::cerr << "settling: t = " << sim.time() << ", kinetic energy per grain = " << ke << "\n";
      }
      std::vector<dem::GrainInit> bed = sim.grain_states();
      for (auto& g : bed) g.velocity.setZero(), g.spin.setZero();
      // Written in cell order (z-major, as the neighbour list's cells): grains that touch are
      // near each other in memory, and a chute flow, which shears layers past each other in x,
      // keeps that order for long. The engine reorders grains itself (run.sort_interval, by
      // default when the run is built and every 1000 steps), so this order matters only to
      // runs with sort_interval = 0.
      const double cell = 1.2;
      auto key = [&](const dem::GrainInit& g) {
        return std::tuple(std::floor(g.position.z() / cell), std::floor(g.position.y() / cell),
                          g.position.x());
      };
      std::stable_sort(bed.begin(), bed.end(),
                       [&](const auto& a, const auto& b) { return key(a) < key(b); });
      std::ofstream out(settled_path);
      if (!out) {
        std::cerr << "dem-bench: cannot write " << settled_path << "\n";
        return kCantCreate;
      }
      out << "# settled bed: " << command << "\n# t = " << sim.time()
          << ", kinetic energy per grain at the end = " << ke << " mgD (velocities zeroed)\n";
      dem::write_grain_states(out, bed);
      if (!out) return kCantCreate;
      std::cerr << "wrote " << bed.size() << " grains to " << settled_path << "\n";
      return 0;
    }

    dem::Simulation sim(scene);
    if (warmup) sim.step(warmup);
    const double round_trip_before = core_round_trip_ns(scene.threads);
    const CoreProbe probe_before = core_probe();
    const std::uint64_t rebuilds_before = sim.neighbor_rebuilds();
    const auto phases_before = sim.thread_phase_times();
    const auto t0 = std::chrono::steady_clock::now();
    const double cpu0 = cpu_seconds();
    sim.step(steps);
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Where each of several threads' time went over the timed steps
    // (Simulation::thread_phase_times): rows, waiting for the others' rows, spills and walls,
    // waiting, kicks, waiting for the end.
    std::vector<dem::Simulation::ThreadPhaseTimes> phases = sim.thread_phase_times();
    const double round_trip_after = core_round_trip_ns(scene.threads);
    const CoreProbe probe_after = core_probe();
    auto probe_json = [&] {
      char out[160];
      std::snprintf(out, sizeof out, "{\"throughput\": [%.4g, %.4g], \"latency\": [%.4g, %.4g]}",
                    probe_before.throughput_ns, probe_after.throughput_ns, probe_before.latency_ns,
                    probe_after.latency_ns);
      return std::string(out);
    };
    auto round_trip_json = [&] {
      if (round_trip_before <= 0) return std::string("null");
      char out[96];
      std::snprintf(out, sizeof out, "{\"before\": %.4g, \"after\": %.4g}", round_trip_before, round_trip_after);
      return std::string(out);
    };
    for (std::size_t t = 0; t < phases.size() && t < phases_before.size(); ++t) {
      dem::Simulation::ThreadPhaseTimes& p = phases[t];
      const dem::Simulation::ThreadPhaseTimes& b = phases_before[t];
      p.rows -= b.rows, p.wait_rows -= b.wait_rows, p.walls -= b.walls;
      p.wait_walls -= b.wait_walls, p.kicks -= b.kicks, p.wait_end -= b.wait_end;
    }
    // The split of the list's pairs between the threads at the end (it follows their measured
    // speeds unless run.thread_shares fixes it).
    const std::vector<double> pair_shares = sim.thread_pair_shares();
    auto shares_text = [&](const char* separator) {
      std::string out;
      for (std::size_t t = 0; t < pair_shares.size(); ++t) {
        char share[32];
        std::snprintf(share, sizeof share, "%s%.4g", t ? separator : "", pair_shares[t]);
        out += share;
      }
      return out;
    };
    auto phases_json = [&] {
      std::ostringstream out;
      out << "[";
      for (std::size_t t = 0; t < phases.size(); ++t) {
        const dem::Simulation::ThreadPhaseTimes& p = phases[t];
        char line[256];
        std::snprintf(line, sizeof line,
                      "%s{\"rows\": %.6g, \"wait_rows\": %.6g, \"walls\": %.6g, \"wait_walls\": %.6g, "
                      "\"kicks\": %.6g, \"wait_end\": %.6g}",
                      t ? ", " : "", p.rows, p.wait_rows, p.walls, p.wait_walls, p.kicks, p.wait_end);
        out << line;
      }
      out << "]";
      return out.str();
    };
    // CPU time of all threads: on a shared, oversubscribed machine the wall time counts the
    // time slices other processes took, the CPU time does not (for one thread it is the
    // measure to compare; for several, wall / cpu shows how much they waited).
    const double cpu = cpu_seconds() - cpu0;
    const std::uint64_t rebuilds = sim.neighbor_rebuilds() - rebuilds_before;
    const double grains = static_cast<double>(sim.grain_count());
    const double throughput = wall > 0 ? grains * static_cast<double>(steps) / wall : 0;
    // Each contact touches two grains (a wall contact one): contacts per grain counts both ends.
    const double contacts_per_grain =
        grains > 0 ? 2.0 * static_cast<double>(sim.contact_count()) / grains : 0;
    const std::uint64_t rss = peak_rss_bytes();
    const std::size_t state_bytes = sim.state_bytes();
    // The skin the lists may take (the smallest is the largest when it is fixed), D.
    const double skin_min = scene.skin_adapts() ? scene.neighbor_skin_min : scene.neighbor_skin;
    // How idle OpenMP threads wait at the barriers of each step: spinning ("active", libgomp's
    // default for a while) wins on dedicated cores and loses badly on a shared, oversubscribed
    // machine, where "passive" (sleep) is several times faster with two threads.
    const char* policy = std::getenv("OMP_WAIT_POLICY");
    const std::string wait_policy = policy ? policy : "unset (libgomp default)";
    if (json) {
      std::printf(
          "{\"particle_steps_per_second\": %.6g, \"steps\": %llu, \"grains\": %zu, "
          "\"threads\": %u, \"wall_seconds\": %.6g, \"cpu_seconds\": %.6g, \"rebuilds\": %llu, "
          "\"contacts_per_grain\": %.6g, \"peak_rss_bytes\": %llu, \"state_bytes_per_grain\": "
          "%.6g, \"energy_audit\": %s, \"neighbor_skin_min\": %.6g, \"neighbor_skin_max\": %.6g, "
          "\"neighbor_skin_at_end\": %.6g, \"simd\": \"%s\", \"engine_instruction_set\": \"%s\", "
          "\"omp_wait_policy\": \"%s\", \"core_round_trip_ns\": %s, \"core_probe_ns\": %s, "
          "\"thread_phase_seconds\": %s, \"thread_pair_shares\": [%s], \"command\": \"%s\"}\n",
          throughput, static_cast<unsigned long long>(steps), sim.grain_count(), scene.threads,
          wall, cpu, static_cast<unsigned long long>(rebuilds), contacts_per_grain,
          static_cast<unsigned long long>(rss), static_cast<double>(state_bytes) / grains,
          scene.energy_audit ? "true" : "false", skin_min, scene.neighbor_skin, sim.neighbor_skin(),
          DEM_BENCH_SIMD, dem::instruction_set(),
          wait_policy.c_str(), round_trip_json().c_str(), probe_json().c_str(), phases_json().c_str(),
          shares_text(", ").c_str(), json_escape(command).c_str());
    } else {
      std::printf("command:             %s\n", command.c_str());
      // The engine's own level: a dispatching build's loader chose it for this CPU.
      std::printf("simd:                engine %s; build %s\n", dem::instruction_set(), DEM_BENCH_SIMD);
      std::printf("OMP_WAIT_POLICY:     %s\n", wait_policy.c_str());
      if (round_trip_before > 0)
        std::printf("core round trip:     %.0f ns before, %.0f ns after (threads 0 and 1; the host's placement)\n",
                    round_trip_before, round_trip_after);
      std::printf("core probe:          throughput %.3g / %.3g ns, latency %.3g / %.3g ns (before / after; "
                  "throughput slower, latency not: the host shares the core)\n",
                  probe_before.throughput_ns, probe_after.throughput_ns, probe_before.latency_ns,
                  probe_after.latency_ns);
      std::printf("grains:              %zu\n", sim.grain_count());
      std::printf("threads:             %u\n", scene.threads);
      if (scene.threads > 1)
        std::printf("pair shares:         %s (the threads' split at the end; %s)\n", shares_text(" ").c_str(),
                    scene.thread_shares.empty() ? "their measured speeds" : "run.thread_shares");
      std::printf("energy audit:        %s (run.energy_audit)\n", scene.energy_audit ? "on" : "off");
      if (scene.skin_adapts())
        std::printf("neighbour skin:      adapts %g-%g D (run.neighbor_skin_min), %g at the end\n",
                    scene.neighbor_skin_min, scene.neighbor_skin, sim.neighbor_skin());
      else
        std::printf("neighbour skin:      fixed %g D (run.neighbor_skin)\n", scene.neighbor_skin);
      std::printf("steps:               %llu (dt = %g)\n", static_cast<unsigned long long>(steps),
                  scene.dt);
      std::printf("wall seconds:        %.4f\n", wall);
      std::printf("cpu seconds:         %.4f (all threads)\n", cpu);
      std::printf("grain-steps/s:       %.4g\n", throughput);
      std::printf("rebuilds:            %llu\n", static_cast<unsigned long long>(rebuilds));
      std::printf("contacts per grain:  %.3f (at the end)\n", contacts_per_grain);
      std::printf("state bytes/grain:   %.1f (grain state + neighbour data + history)\n",
                  static_cast<double>(state_bytes) / grains);
      std::printf("peak RSS:            %.1f MiB\n", static_cast<double>(rss) / (1 << 20));
      for (std::size_t t = 0; phases.size() > 1 && t < phases.size(); ++t) {  // one thread is not timed
        const dem::Simulation::ThreadPhaseTimes& p = phases[t];
        std::printf("thread %zu phases:     rows %.4f, waiting %.4f, spills+walls %.4f, waiting %.4f, "
                    "kicks %.4f, waiting for the end %.4f (s)\n",
                    t, p.rows, p.wait_rows, p.walls, p.wait_walls, p.kicks, p.wait_end);
      }
      if (scene.energy_audit) {
        // At full precision: builds that should compute alike are compared on these too.
        const dem::EnergyAudit e = sim.energy();
        std::printf("energy audit at end: residual %.17g, gravity work %.17g, normal damping %.17g, "
                    "tangential damping %.17g, sliding %.17g, elastic %.17g (mgD)\n",
                    e.residual, e.gravity_work, e.dissipated_normal_damping,
                    e.dissipated_tangential_damping, e.dissipated_sliding, e.elastic);
      }
    }
    if (!final_path.empty()) {
      // The state at the end, at full precision: two engines (or builds) that should move the
      // grains alike are compared with cmp. Written after the measurement is printed, so a
      // path that cannot be written loses nothing of it.
      std::ofstream out(final_path);
      out << "# final state: " << command << "\n# t = " << sim.time() << "\n";
      dem::write_grain_states(out, sim.grain_states());
      if (!out) {
        std::cerr << "dem-bench: cannot write the final state to " << final_path << "\n";
        return kCantCreate;
      }
    }
  } catch (const dem::SimulationError& e) {
    std::cerr << "dem-bench: the run failed: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "dem-bench: " << e.what() << "\n";
    return kInternal;
  }
  return 0;
}
