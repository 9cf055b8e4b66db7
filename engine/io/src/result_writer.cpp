#include "dem/io/result_writer.hpp"

#include <H5Cpp.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <vector>

#include "dem/simulation.hpp"
#include "observables_writer.hpp"

namespace dem::io {
namespace {

// Rows per chunk of the extendible datasets: a chunk of doubles is 8 KiB per column, small
// enough that a short run does not bloat the file, large enough that a long one (10^4 to 10^5
// samples) stays a few chunks.
constexpr hsize_t kChunkRows = 1024;

struct EnergyField {
  const char* name;
  double EnergyAudit::*member;
};
constexpr std::array kEnergyFields{
    EnergyField{"gravity_work", &EnergyAudit::gravity_work},
    EnergyField{"kinetic_translational", &EnergyAudit::kinetic_translational},
    EnergyField{"kinetic_rotational", &EnergyAudit::kinetic_rotational},
    EnergyField{"elastic", &EnergyAudit::elastic},
    EnergyField{"dissipated_normal_damping", &EnergyAudit::dissipated_normal_damping},
    EnergyField{"dissipated_tangential_damping", &EnergyAudit::dissipated_tangential_damping},
    EnergyField{"dissipated_sliding", &EnergyAudit::dissipated_sliding},
    EnergyField{"residual", &EnergyAudit::residual},
};

void write_string_attribute(H5::H5Object& where, const char* name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  if (where.attrExists(name)) where.removeAttr(name);
  H5::Attribute attribute = where.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  attribute.write(type, value);
}

template <typename T>
void write_scalar_attribute(H5::H5Object& where, const char* name, const H5::PredType& type,
                            T value) {
  if (where.attrExists(name)) where.removeAttr(name);
  H5::Attribute attribute = where.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  attribute.write(type, &value);
}

// An extendible dataset of rows of `width` numbers, growing along its first dimension.
class Series {
 public:
  Series(H5::Group& group, const char* name, const H5::PredType& type, hsize_t width,
         const char* units)
      : type_(type), width_(width) {
    const int rank = width_ == 1 ? 1 : 2;
    const hsize_t dims[2] = {0, width_};
    const hsize_t max_dims[2] = {H5S_UNLIMITED, width_};
    const hsize_t chunk[2] = {kChunkRows, width_};
    H5::DSetCreatPropList properties;
    properties.setChunk(rank, chunk);
    dataset_ = group.createDataSet(name, type_, H5::DataSpace(rank, dims, max_dims), properties);
    write_string_attribute(dataset_, "units", units);
  }

  // Opens an existing series (of a result file being resumed), with the rows it holds.
  Series(H5::Group& group, const char* name, const H5::PredType& type, hsize_t width)
      : dataset_(group.openDataSet(name)), type_(type), width_(width) {
    hsize_t dims[2] = {0, 0};
    H5::DataSpace space = dataset_.getSpace();
    if (space.getSimpleExtentNdims() != (width_ == 1 ? 1 : 2))
      throw ResultFileError(std::string("dataset ") + name + " has an unexpected shape");
    space.getSimpleExtentDims(dims);
    rows_ = dims[0];
  }

  hsize_t rows() const { return rows_; }

  // Keeps the first `rows` rows (H5Dset_extent shrinks a chunked dataset).
  void truncate(hsize_t rows) {
    if (rows >= rows_) return;
    const hsize_t new_dims[2] = {rows, width_};
    dataset_.extend(new_dims);
    rows_ = rows;
  }

  template <typename T>
  std::vector<T> read_all() {
    std::vector<T> values(rows_ * width_);
    if (!values.empty()) dataset_.read(values.data(), type_);
    return values;
  }

  // Appends rows (row-major, width_ values each) after the rows already on disk.
  void append(const void* rows, hsize_t row_count) {
    if (row_count == 0) return;
    const int rank = width_ == 1 ? 1 : 2;
    const hsize_t new_dims[2] = {rows_ + row_count, width_};
    dataset_.extend(new_dims);
    H5::DataSpace file_space = dataset_.getSpace();
    const hsize_t offset[2] = {rows_, 0};
    const hsize_t count[2] = {row_count, width_};
    file_space.selectHyperslab(H5S_SELECT_SET, count, offset);
    const H5::DataSpace memory_space(rank, count);
    dataset_.write(rows, type_, memory_space, file_space);
    rows_ += row_count;
  }

 private:
  H5::DataSet dataset_;
  H5::PredType type_;
  hsize_t width_;
  hsize_t rows_ = 0;
};

std::string describe(const H5::Exception& e) {
  return e.getFuncName() + ": " + e.getDetailMsg();
}

}  // namespace

const char* run_end_name(RunEnd end) {
  switch (end) {
    case RunEnd::kDuration: return "duration";
    case RunEnd::kCancelled: return "cancelled";
    case RunEnd::kFailed: return "failed";
    case RunEnd::kSteadyWindowComplete: return "steady_window_complete";
    case RunEnd::kMaxTimeBeforeSteady: return "max_time_before_steady";
  }
  return "unknown";
}

struct ResultWriter::Impl {
  Impl(const std::string& path, ResultMetadata m, unsigned flags = H5F_ACC_TRUNC)
      : metadata(std::move(m)), file(path, flags) {}

  ResultMetadata metadata;
  H5::H5File file;
  std::unique_ptr<Series> time, step, mean_velocity, kinetic_energy, steps_per_second;
  std::vector<std::unique_ptr<Series>> energy_series;  // in the order of kEnergyFields

  // Samples not yet on disk, column by column.
  std::vector<double> pending_time, pending_velocity, pending_kinetic, pending_rate;
  std::vector<std::uint64_t> pending_step;
  std::array<std::vector<double>, kEnergyFields.size()> pending_energy;

  std::uint64_t written = 0;
  std::string error;
  double next_snapshot = 0;  // time of the next grain snapshot
  // Resumed: the times of the samples kept, to replay the snapshot schedule (on_resume).
  std::vector<double> resumed_times;

  // Moves next_snapshot past a sample at `time`; true if that sample gets a snapshot.
  bool snapshot_due(double time, double every) {
    if (!(every > 0 && time >= next_snapshot - 1e-9 * std::max(1.0, time))) return false;
    while (next_snapshot <= time + 1e-9 * std::max(1.0, time)) next_snapshot += every;
    return true;
  }

  void buffer(const Sample& s) {
    pending_time.push_back(s.time);
    pending_step.push_back(s.step);
    pending_velocity.insert(pending_velocity.end(),
                            {s.mean_velocity.x(), s.mean_velocity.y(), s.mean_velocity.z()});
    pending_kinetic.push_back(s.kinetic_energy);
    pending_rate.push_back(s.steps_per_second);
    for (std::size_t i = 0; i < kEnergyFields.size(); ++i)
      pending_energy[i].push_back(s.energy.*kEnergyFields[i].member);
  }

  void flush() {
    const hsize_t n = pending_time.size();
    time->append(pending_time.data(), n);
    step->append(pending_step.data(), n);
    mean_velocity->append(pending_velocity.data(), n);
    kinetic_energy->append(pending_kinetic.data(), n);
    steps_per_second->append(pending_rate.data(), n);
    for (std::size_t i = 0; i < kEnergyFields.size(); ++i) {
      energy_series[i]->append(pending_energy[i].data(), n);
      pending_energy[i].clear();
    }
    written += n;
    pending_time.clear();
    pending_step.clear();
    pending_velocity.clear();
    pending_kinetic.clear();
    pending_rate.clear();
    file.flush(H5F_SCOPE_GLOBAL);
  }

  void write_grains(const char* name, const Simulation& sim) {
    const std::vector<GrainInit> grains = sim.grain_states();
    constexpr hsize_t kColumns = 10;
    std::vector<double> rows;
    rows.reserve(grains.size() * kColumns);
    for (const GrainInit& g : grains)
      rows.insert(rows.end(), {g.position.x(), g.position.y(), g.position.z(), g.velocity.x(),
                               g.velocity.y(), g.velocity.z(), g.spin.x(), g.spin.y(),
                               g.spin.z(), g.diameter});
    H5::Group group = file.exists("grains") ? file.openGroup("grains") : file.createGroup("grains");
    const hsize_t dims[2] = {grains.size(), kColumns};
    H5::DataSet dataset = group.createDataSet(name, H5::PredType::NATIVE_DOUBLE,
                                              H5::DataSpace(2, dims));
    if (!rows.empty()) dataset.write(rows.data(), H5::PredType::NATIVE_DOUBLE);
    write_string_attribute(dataset, "columns", "x y z vx vy vz wx wy wz diameter");
    write_scalar_attribute(dataset, "time", H5::PredType::NATIVE_DOUBLE, sim.time());
    write_scalar_attribute(dataset, "step", H5::PredType::NATIVE_UINT64,
                           static_cast<std::uint64_t>(sim.step_count()));
  }

  // Runs one write; a failure is remembered and turns the writer off, never thrown into the
  // engine (which would lose the run's outcome).
  template <typename F>
  void guarded(F&& f) {
    if (!error.empty()) return;
    try {
      f();
    } catch (const H5::Exception& e) {
      error = describe(e);
    }
  }
};

ResultWriter::ResultWriter(const std::string& path, ResultMetadata metadata)
{
  H5::Exception::dontPrint();
  if (metadata.flush_every == 0) metadata.flush_every = 1;
  try {
    impl_ = std::make_unique<Impl>(path, std::move(metadata));
    Impl& m = *impl_;
    write_string_attribute(m.file, "case", m.metadata.case_json);
    write_string_attribute(m.file, "code_version", m.metadata.code_version);
    write_string_attribute(m.file, "units", kReducedUnits);
    write_string_attribute(m.file, "end", "running");
    write_string_attribute(m.file, "error", "");
    H5::Group timeseries = m.file.createGroup("timeseries");
    m.time = std::make_unique<Series>(timeseries, "time", H5::PredType::NATIVE_DOUBLE, 1,
                                      "sqrt(D/g)");
    m.step = std::make_unique<Series>(timeseries, "step", H5::PredType::NATIVE_UINT64, 1, "1");
    m.mean_velocity = std::make_unique<Series>(timeseries, "mean_velocity",
                                               H5::PredType::NATIVE_DOUBLE, 3, "sqrt(gD)");
    m.kinetic_energy = std::make_unique<Series>(timeseries, "kinetic_energy",
                                                H5::PredType::NATIVE_DOUBLE, 1, "mgD");
    m.steps_per_second = std::make_unique<Series>(timeseries, "steps_per_second",
                                                  H5::PredType::NATIVE_DOUBLE, 1, "1/s");
    H5::Group energy = m.file.createGroup("energy");
    for (const EnergyField& field : kEnergyFields)
      m.energy_series.push_back(std::make_unique<Series>(energy, field.name,
                                                         H5::PredType::NATIVE_DOUBLE, 1, "mgD"));
    m.file.flush(H5F_SCOPE_GLOBAL);
  } catch (const H5::Exception& e) {
    throw ResultFileError("cannot create result file " + path + ": " + describe(e));
  }
}

ResultWriter::ResultWriter(const std::string& path, ResultMetadata metadata, ResumeAt resume) {
  H5::Exception::dontPrint();
  if (metadata.flush_every == 0) metadata.flush_every = 1;
  const std::string where = "cannot resume result file " + path + ": ";
  try {
    impl_ = std::make_unique<Impl>(path, std::move(metadata), H5F_ACC_RDWR);
    Impl& m = *impl_;
    H5::Group timeseries = m.file.openGroup("timeseries");
    m.time = std::make_unique<Series>(timeseries, "time", H5::PredType::NATIVE_DOUBLE, 1);
    m.step = std::make_unique<Series>(timeseries, "step", H5::PredType::NATIVE_UINT64, 1);
    m.mean_velocity =
        std::make_unique<Series>(timeseries, "mean_velocity", H5::PredType::NATIVE_DOUBLE, 3);
    m.kinetic_energy =
        std::make_unique<Series>(timeseries, "kinetic_energy", H5::PredType::NATIVE_DOUBLE, 1);
    m.steps_per_second =
        std::make_unique<Series>(timeseries, "steps_per_second", H5::PredType::NATIVE_DOUBLE, 1);
    H5::Group energy = m.file.openGroup("energy");
    for (const EnergyField& field : kEnergyFields)
      m.energy_series.push_back(
          std::make_unique<Series>(energy, field.name, H5::PredType::NATIVE_DOUBLE, 1));
    std::vector<Series*> all = {m.time.get(), m.step.get(), m.mean_velocity.get(),
                                m.kinetic_energy.get(), m.steps_per_second.get()};
    for (auto& e : m.energy_series) all.push_back(e.get());

    // Rows on disk in every series (a crash between two appends leaves some columns longer),
    // then those of them up to the checkpoint's step.
    hsize_t rows = m.step->rows();
    for (Series* s : all) rows = std::min(rows, s->rows());
    const std::vector<std::uint64_t> steps = m.step->read_all<std::uint64_t>();
    hsize_t keep = 0;
    while (keep < rows && steps[keep] <= resume.checkpoint_step) ++keep;

    // Samples are at every multiple of steps_per_sample: the file must hold all of those up to
    // the checkpoint's step, or the resumed series would have a hole.
    if (!m.file.nameExists("scene"))
      throw ResultFileError(where + "no /scene group (the run never started?)");
    H5::Group scene = m.file.openGroup("scene");
    double dt = 0, sample_interval = 0;
    scene.openAttribute("dt").read(H5::PredType::NATIVE_DOUBLE, &dt);
    scene.openAttribute("sample_interval").read(H5::PredType::NATIVE_DOUBLE, &sample_interval);
    // As Simulation::steps_per_sample().
    const std::uint64_t per_sample =
        std::max<std::uint64_t>(1, static_cast<std::uint64_t>(std::llround(sample_interval / dt)));
    const std::uint64_t expected = resume.checkpoint_step / per_sample + 1;
    if (keep != expected)
      throw ResultFileError(where + "it holds " + std::to_string(keep) +
                            " samples up to step " + std::to_string(resume.checkpoint_step) +
                            ", a run sampled every " + std::to_string(per_sample) +
                            " steps has " + std::to_string(expected));
    for (Series* s : all) s->truncate(keep);
    m.written = keep;
    m.resumed_times = m.time->read_all<double>();

    if (m.file.nameExists("grains")) {
      H5::Group grains = m.file.openGroup("grains");
      if (grains.nameExists("final")) grains.unlink("final");
    }
    // Grain snapshots are written as the run goes (on_sample): drop those after the checkpoint.
    if (m.file.nameExists("snapshots")) {
      H5::Group snapshots = m.file.openGroup("snapshots");
      std::vector<std::string> after;
      for (hsize_t k = 0; k < snapshots.getNumObjs(); ++k) {
        const std::string name = snapshots.getObjnameByIdx(k);
        std::uint64_t step = 0;
        snapshots.openDataSet(name).openAttribute("step").read(H5::PredType::NATIVE_UINT64,
                                                               &step);
        if (step > resume.checkpoint_step) after.push_back(name);
      }
      for (const std::string& name : after) snapshots.unlink(name);
    }
    // The observables of a run that stopped (on_finish): the resumed run's on_finish writes
    // those of the whole run; until then the file has none, as a running one.
    for (const char* group : {"profiles", "maps", "summary"})
      if (m.file.nameExists(group)) m.file.unlink(group);
    write_string_attribute(m.file, "end", "running");
    write_string_attribute(m.file, "error", "");
    m.file.flush(H5F_SCOPE_GLOBAL);
  } catch (const H5::Exception& e) {
    throw ResultFileError(where + describe(e));
  }
}

ResultWriter::~ResultWriter() = default;

void ResultWriter::on_start(const Simulation& sim, const Sample& first) {
  impl_->guarded([&] {
    Impl& m = *impl_;
    const Scene& scene = sim.scene();
    write_scalar_attribute(m.file, "grain_count", H5::PredType::NATIVE_UINT64,
                           static_cast<std::uint64_t>(sim.grain_count()));
    // The scene as the engine ran it, defaults filled in, for analysis scripts.
    H5::Group group = m.file.createGroup("scene");
    const auto number = [&](const char* name, double value) {
      write_scalar_attribute(group, name, H5::PredType::NATIVE_DOUBLE, value);
    };
    number("length", scene.length);
    number("width", scene.width);
    number("inclination_deg", scene.inclination * 180 / std::numbers::pi);
    number("dt", scene.dt);
    number("duration", scene.duration);
    number("sample_interval", scene.sample_interval);
    write_scalar_attribute(group, "seed", H5::PredType::NATIVE_UINT64, scene.seed);
    if (m.metadata.write_grain_states) m.write_grains("initial", sim);
  });
  on_sample(sim, first);
}

void ResultWriter::on_resume(const Simulation& sim, const Sample&) {
  // The schedule of the uninterrupted run is a function of its sample times: replay those kept.
  Impl& m = *impl_;
  const double every = sim.scene().observables.snapshot_interval;
  m.next_snapshot = 0;
  for (double t : m.resumed_times) m.snapshot_due(t, every);
  m.resumed_times.clear();
}

void ResultWriter::on_sample(const Simulation& sim, const Sample& sample) {
  impl_->guarded([&] {
    impl_->buffer(sample);
    if (impl_->pending_time.size() >= impl_->metadata.flush_every) impl_->flush();
    // Grain snapshots every observables.snapshot_interval (/snapshots, docs/result-file.md).
    if (impl_->snapshot_due(sample.time, sim.scene().observables.snapshot_interval))
      write_snapshot(impl_->file, sim);
  });
}

void ResultWriter::on_checkpoint(const Simulation&) {
  impl_->guarded([&] { impl_->flush(); });
}

void ResultWriter::on_finish(const Simulation& sim, const RunOutcome& outcome) {
  impl_->guarded([&] {
    Impl& m = *impl_;
    m.flush();
    if (m.metadata.write_grain_states) m.write_grains("final", sim);
    if (m.metadata.observables) write_observables(m.file, m.metadata.observables->summary());
    write_string_attribute(m.file, "end", run_end_name(outcome.end));
    write_string_attribute(m.file, "error", outcome.message);
    m.file.flush(H5F_SCOPE_GLOBAL);
  });
}

std::uint64_t ResultWriter::samples_written() const { return impl_->written; }
const std::string& ResultWriter::error() const { return impl_->error; }

}  // namespace dem::io
