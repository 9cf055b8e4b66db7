#include "dem/observables/profiles.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include "dem/observables/volume.hpp"
#include "dem/simulation.hpp"
#include "saved_state.hpp"

namespace dem::observables {
namespace {

constexpr std::size_t kMaxBlocks = 256;
constexpr double kInf = std::numeric_limits<double>::infinity();

long bin_of(double v, double width) { return static_cast<long>(std::floor(v / width)); }
// The last bin a sphere reaches into with its top at v: a top exactly on a boundary adds nothing
// above it.
long top_bin_of(double v, double width) {
  return static_cast<long>(std::ceil(v / width)) - 1;
}

}  // namespace

void ProfileAccumulator::Sums::grow(std::size_t n) {
  if (volume.size() >= n) return;
  for (auto* v : {&volume, &vx, &vy, &vz}) v->resize(n, 0.0);
}

void ProfileAccumulator::Sums::add_from(const Sums& other) {
  grow(other.volume.size());
  for (std::size_t i = 0; i < other.volume.size(); ++i) {
    volume[i] += other.volume[i];
    vx[i] += other.vx[i];
    vy[i] += other.vy[i];
    vz[i] += other.vz[i];
  }
}

ProfileAccumulator::ProfileAccumulator(double length, double width,
                                       const ObservablesConfig& config)
    : length_(length), width_(width), config_(config), block_time_(config.block_time) {
  ny_ = std::max<std::size_t>(1, static_cast<std::size_t>(std::ceil(width_ / config_.map_bin - 1e-9)));
}

void ProfileAccumulator::cut() {
  cut_pending_ = true;
}

void ProfileAccumulator::add(const GrainArrays& g, double time) {
  if (cut_pending_) ++epoch_;
  if (blocks_.empty() || cut_pending_ || time >= blocks_.back().t_first + block_time_ - 1e-9) {
    if (blocks_.size() >= kMaxBlocks) merge_blocks();
    Block b;
    b.t_first = time;
    b.epoch = epoch_;
    blocks_.push_back(std::move(b));
  }
  cut_pending_ = false;
  Block& b = blocks_.back();
  b.t_last = time;
  ++b.samples;

  const double dz = config_.bin_height, dm = config_.map_bin;
  const double centre_y = 0.5 * width_, half = config_.centre_half_width;
  const std::size_t n = g.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double y = g.y[i], z = g.z[i], r = g.radius[i];
    if (!(z <= config_.max_height)) {
      ++above_;
      continue;
    }
    const double vx = g.vx[i], vy = g.vy[i], vz = g.vz[i];
    const bool centre = std::abs(y - centre_y) <= half;
    // Height profiles: exact slabs; the first bin also takes what is below the base.
    const long lo = std::max(0L, bin_of(z - r, dz)), hi = std::max(0L, top_bin_of(z + r, dz));
    b.full.grow(static_cast<std::size_t>(hi) + 1);
    if (centre) b.centre.grow(static_cast<std::size_t>(hi) + 1);
    for (long k = lo; k <= hi; ++k) {
      const double z0 = k == 0 ? -kInf : k * dz;
      const double v = sphere_slab_volume(z, r, z0, (k + 1) * dz);
      if (v <= 0) continue;
      const std::size_t at = static_cast<std::size_t>(k);
      for (Sums* s : {&b.full, centre ? &b.centre : nullptr}) {
        if (!s) continue;
        s->volume[at] += v;
        s->vx[at] += v * vx;
        s->vy[at] += v * vy;
        s->vz[at] += v * vz;
      }
    }
    // Maps: prisms along x; the edge bins take what is beyond the walls and below the base.
    const long mlo = std::max(0L, bin_of(z - r, dm)), mhi = std::max(0L, top_bin_of(z + r, dm));
    const long ylo = std::clamp(bin_of(y - r, dm), 0L, static_cast<long>(ny_) - 1);
    const long yhi = std::clamp(top_bin_of(y + r, dm), 0L, static_cast<long>(ny_) - 1);
    b.map.grow((static_cast<std::size_t>(mhi) + 1) * ny_);
    for (long kz = mlo; kz <= mhi; ++kz) {
      const double z0 = kz == 0 ? -kInf : kz * dm, z1 = (kz + 1) * dm;
      for (long ky = ylo; ky <= yhi; ++ky) {
        const double y0 = ky == 0 ? -kInf : ky * dm;
        const double y1 = ky == static_cast<long>(ny_) - 1 ? kInf : (ky + 1) * dm;
        const double v = sphere_prism_volume(y, z, r, y0, y1, z0, z1);
        if (v <= 0) continue;
        const std::size_t at = static_cast<std::size_t>(kz) * ny_ + static_cast<std::size_t>(ky);
        b.map.volume[at] += v;
        b.map.vx[at] += v * vx;
        b.map.vy[at] += v * vy;
        b.map.vz[at] += v * vz;
      }
    }
  }
}

void ProfileAccumulator::merge_blocks() {
  std::vector<Block> merged;
  merged.reserve(blocks_.size() / 2 + 1);
  for (std::size_t i = 0; i < blocks_.size();) {
    Block b = std::move(blocks_[i]);
    if (i + 1 < blocks_.size() && blocks_[i + 1].epoch == b.epoch) {
      const Block& next = blocks_[i + 1];
      b.t_last = next.t_last;
      b.samples += next.samples;
      b.centre.add_from(next.centre);
      b.full.add_from(next.full);
      b.map.add_from(next.map);
      i += 2;
    } else {
      i += 1;
    }
    merged.push_back(std::move(b));
  }
  blocks_ = std::move(merged);
  block_time_ *= 2;
}

// Layout: .state = block_time, epoch, cut pending, grains above, blocks, ny; .blocks = per
// block t_first, t_last, samples, epoch and the bins of its centre, full-width and map sums;
// .sums = per block the centre, full-width then map sums, each volume, vx, vy, vz.
void ProfileAccumulator::save_state(ObserverData& out, const std::string& prefix) const {
  using detail::encode_count;
  out[prefix + ".state"] = {block_time_,
                            encode_count(epoch_),
                            cut_pending_ ? 1.0 : 0.0,
                            encode_count(above_),
                            encode_count(blocks_.size()),
                            encode_count(ny_)};
  std::vector<double>& blocks = out[prefix + ".blocks"];
  std::vector<double>& sums = out[prefix + ".sums"];
  blocks.clear();
  sums.clear();
  for (const Block& b : blocks_) {
    blocks.insert(blocks.end(), {b.t_first, b.t_last, encode_count(b.samples),
                                 encode_count(b.epoch), encode_count(b.centre.volume.size()),
                                 encode_count(b.full.volume.size()),
                                 encode_count(b.map.volume.size())});
    for (const Sums* s : {&b.centre, &b.full, &b.map})
      for (const std::vector<double>* v : {&s->volume, &s->vx, &s->vy, &s->vz})
        sums.insert(sums.end(), v->begin(), v->end());
  }
}

void ProfileAccumulator::restore_state(const ObserverData& in, const std::string& prefix) {
  detail::SavedArray state(in, prefix + ".state");
  detail::SavedArray blocks(in, prefix + ".blocks");
  detail::SavedArray sums(in, prefix + ".sums");
  const double block_time = state.real();
  const auto epoch = static_cast<unsigned>(state.count());
  const bool cut_pending = state.flag();
  const std::uint64_t above = state.count();
  const std::uint64_t count = state.count();
  if (state.count() != ny_)
    throw std::invalid_argument("observer state: " + prefix +
                                " was saved with another number of map columns");
  state.done();
  std::vector<Block> restored(static_cast<std::size_t>(count));
  for (Block& b : restored) {
    b.t_first = blocks.real();
    b.t_last = blocks.real();
    b.samples = static_cast<std::size_t>(blocks.count());
    b.epoch = static_cast<unsigned>(blocks.count());
    const std::size_t n_centre = blocks.count(), n_full = blocks.count(), n_map = blocks.count();
    const std::pair<Sums*, std::size_t> parts[] = {
        {&b.centre, n_centre}, {&b.full, n_full}, {&b.map, n_map}};
    for (auto [s, n] : parts)
      for (std::vector<double>* v : {&s->volume, &s->vx, &s->vy, &s->vz}) sums.reals(*v, n);
  }
  blocks.done();
  sums.done();
  block_time_ = block_time;
  epoch_ = epoch;
  cut_pending_ = cut_pending;
  above_ = above;
  blocks_ = std::move(restored);
}

std::size_t ProfileAccumulator::samples() const {
  std::size_t n = 0;
  for (const Block& b : blocks_) n += b.samples;
  return n;
}

std::vector<const ProfileAccumulator::Block*> ProfileAccumulator::window(double t_begin,
                                                                         double t_end) const {
  std::vector<const Block*> out;
  const double eps = 1e-9 * std::max(1.0, std::abs(t_end));
  for (const Block& b : blocks_)
    if (b.t_first >= t_begin - eps && b.t_last <= t_end + eps) out.push_back(&b);
  return out;
}

HeightProfiles ProfileAccumulator::profiles(double t_begin, double t_end) const {
  HeightProfiles p;
  p.bin_height = config_.bin_height;
  const auto blocks = window(t_begin, t_end);
  Sums centre, full;
  for (const Block* b : blocks) {
    centre.add_from(b->centre);
    full.add_from(b->full);
    p.samples += b->samples;
  }
  if (!blocks.empty()) {
    p.window_begin = blocks.front()->t_first;
    p.window_end = blocks.back()->t_last;
  }
  const std::size_t nz = std::max(centre.volume.size(), full.volume.size());
  centre.grow(nz);
  full.grow(nz);
  const double dz = config_.bin_height;
  const double samples = static_cast<double>(std::max<std::size_t>(1, p.samples));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto fill = [&](const Sums& s, double bin_volume, RegionProfile& out) {
    out.phi.resize(nz);
    out.vx.resize(nz);
    out.vy.resize(nz);
    out.vz.resize(nz);
    for (std::size_t k = 0; k < nz; ++k) {
      out.phi[k] = s.volume[k] / (samples * bin_volume);
      const bool any = s.volume[k] > 0;
      out.vx[k] = any ? s.vx[k] / s.volume[k] : nan;
      out.vy[k] = any ? s.vy[k] / s.volume[k] : nan;
      out.vz[k] = any ? s.vz[k] / s.volume[k] : nan;
    }
  };
  // The centre region is cut by the walls if 2 * half-width > W.
  const double centre_width = std::min(2 * config_.centre_half_width, width_);
  fill(centre, length_ * centre_width * dz, p.centre);
  fill(full, length_ * width_ * dz, p.full_width);
  p.z.resize(nz);
  for (std::size_t k = 0; k < nz; ++k) p.z[k] = (static_cast<double>(k) + 0.5) * dz;
  return p;
}

CrossSectionMaps ProfileAccumulator::maps(double t_begin, double t_end) const {
  CrossSectionMaps m;
  m.bin = config_.map_bin;
  Sums sum;
  for (const Block* b : window(t_begin, t_end)) {
    sum.add_from(b->map);
    m.samples += b->samples;
  }
  const std::size_t nz = sum.volume.size() / ny_;
  const double d = config_.map_bin;
  const double samples = static_cast<double>(std::max<std::size_t>(1, m.samples));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  m.y.resize(ny_);
  for (std::size_t k = 0; k < ny_; ++k)
    m.y[k] = 0.5 * (k * d + std::min(width_, (k + 1) * d));
  m.z.resize(nz);
  for (std::size_t k = 0; k < nz; ++k) m.z[k] = (static_cast<double>(k) + 0.5) * d;
  const std::size_t cells = nz * ny_;
  m.phi.resize(cells);
  m.vx.resize(cells);
  m.vy.resize(cells);
  m.vz.resize(cells);
  for (std::size_t c = 0; c < cells; ++c) {
    const std::size_t ky = c % ny_;
    const double dy = std::min(width_, (ky + 1) * d) - ky * d;
    m.phi[c] = sum.volume[c] / (samples * length_ * dy * d);
    const bool any = sum.volume[c] > 0;
    m.vx[c] = any ? sum.vx[c] / sum.volume[c] : nan;
    m.vy[c] = any ? sum.vy[c] / sum.volume[c] : nan;
    m.vz[c] = any ? sum.vz[c] / sum.volume[c] : nan;
  }
  return m;
}

}  // namespace dem::observables
