// Height profiles and (y, z) cross-section maps of the volume fraction and the velocity,
// averaged over x and over the samples of a time window (physics.md, "What a run measures").
//
// Volume fraction: each sphere adds to a bin the exact part of its volume inside it
// (volume.hpp: spherical caps in z; circular segments in y, integrated over z, for the maps),
// so phi(z) sums to the grains' volume with no binning noise from the bin size. The sliver of
// a grain overlapping the base or a side wall counts in the first bin (volume is conserved).
// phi of a bin = (sum over samples and grains of the volume inside) / (samples * bin volume):
//   full width:  bin volume L * W * dz
//   centre:      grains whose centre has |y - W/2| <= centre_half_width, bin volume
//                L * 2 * centre_half_width * dz (the study's 2 D: L * 4 * dz)
//   maps:        bin volume L * dy * dz (the last y bin is cut at W if W is not a multiple)
// Velocities are mass-weighted: v(bin) = sum m_i s_ib v_i / sum m_i s_ib, with s_ib the share
// of grain i's volume in the bin, summed over the samples of the window (a Favre average).
// All grains have the same density, so that is the volume-weighted mean. A bin no grain ever
// reached has velocity NaN and phi 0.
//
// Samples are summed in blocks of block_time (and a block ends at every cut(), e.g. at the
// start of the stationary window), so that any window made of whole blocks can be averaged
// after the fact. Past 256 blocks, neighbouring blocks are merged two by two (never across a
// cut) and block_time doubles: memory stays bounded whatever the duration.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "dem/checkpoint.hpp"
#include "dem/observables/config.hpp"

namespace dem {
struct GrainArrays;
}

namespace dem::observables {

struct RegionProfile {
  std::vector<double> phi, vx, vy, vz;  // one value per z bin
};

struct HeightProfiles {
  double bin_height = 0;
  std::vector<double> z;  // bin centres, D
  RegionProfile centre, full_width;
  // The samples averaged: first and last sample time, count.
  double window_begin = 0, window_end = 0;
  std::size_t samples = 0;
};

struct CrossSectionMaps {
  double bin = 0;
  std::vector<double> y, z;  // bin centres, D
  // z.size() rows of y.size() values: value(iz, iy) = v[iz * y.size() + iy].
  std::vector<double> phi, vx, vy, vz;
  std::size_t samples = 0;
};

class ProfileAccumulator {
 public:
  ProfileAccumulator(double length, double width, const ObservablesConfig& config);

  // Adds the state at `time` (a sample of the run).
  void add(const GrainArrays& grains, double time);
  // The next sample starts a new block: windows may begin there exactly.
  void cut();

  // Averages over the blocks whose samples all lie in [t_begin, t_end].
  HeightProfiles profiles(double t_begin, double t_end) const;
  CrossSectionMaps maps(double t_begin, double t_end) const;

  std::size_t samples() const;
  std::size_t blocks() const { return blocks_.size(); }
  std::uint64_t grains_above_max_height() const { return above_; }
  double block_time() const { return block_time_; }

  // The running state (every block with its sums, the block time, cuts, the grains left out),
  // as the arrays prefix + ".state", ".blocks" and ".sums" of `out`, for a checkpoint;
  // restore_state puts it back, bit for bit (the geometry and options are the constructor's).
  // Throws std::invalid_argument if `in` does not hold it or was saved with another map width.
  void save_state(ObserverData& out, const std::string& prefix) const;
  void restore_state(const ObserverData& in, const std::string& prefix);

 private:
  struct Sums {
    std::vector<double> volume, vx, vy, vz;  // sum of volume inside, and of volume * v
    void grow(std::size_t n);
    void add_from(const Sums& other);
  };
  struct Block {
    double t_first = 0, t_last = 0;
    std::size_t samples = 0;
    unsigned epoch = 0;  // cut()s before the block
    Sums centre, full, map;
  };
  std::vector<const Block*> window(double t_begin, double t_end) const;
  void merge_blocks();

  double length_, width_;
  ObservablesConfig config_;
  double block_time_;
  std::size_t ny_;
  unsigned epoch_ = 0;
  bool cut_pending_ = false;
  std::vector<Block> blocks_;
  std::uint64_t above_ = 0;
};

}  // namespace dem::observables
