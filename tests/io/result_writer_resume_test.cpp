// ResultWriter resume: a run stopped after its last periodic checkpoint (as by a kill -9: the
// result file holds samples past the checkpoint and even a /grains/final), resumed from the
// checkpoint file with ResultWriter::resume, ends with the same result file as an
// uninterrupted run: every dataset of /timeseries (but the wall-clock steps_per_second),
// /energy and /grains equal, number for number.
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <cstring>
#include <filesystem>
#include <stop_token>
#include <string>
#include <vector>

#include "dem/io/checkpoint_file.hpp"
#include "dem/io/result_writer.hpp"
#include "dem/simulation.hpp"
#include "io_test_util.hpp"

namespace dem::io {
namespace {

namespace fs = std::filesystem;

struct StopAt : Observer {
  std::stop_source source;
  std::uint64_t step;
  explicit StopAt(std::uint64_t s) : step(s) {}
  void on_sample(const Simulation&, const Sample& s) override {
    if (s.step == step) source.request_stop();
  }
};

// Writes the periodic checkpoints only (those at multiples of `every`), as if the process had
// been killed before the checkpoint of its stop; checks that the result file had every sample
// of the checkpoint's step flushed when it was written.
struct PeriodicOnly : CheckpointSink {
  CheckpointFileSink file;
  const ResultWriter* writer;
  std::uint64_t every, per_sample;
  int unflushed = 0;
  PeriodicOnly(fs::path path, const ResultWriter* w, std::uint64_t e, std::uint64_t p)
      : file(std::move(path)), writer(w), every(e), per_sample(p) {}
  void write(const SimulationState& s) override {
    if (writer->samples_written() != s.step / per_sample + 1) ++unflushed;
    if (s.step % every == 0) file.write(s);
  }
};

std::vector<double> read_doubles(const H5::H5File& f, const std::string& name) {
  H5::DataSet d = f.openDataSet(name);
  std::vector<double> v(static_cast<std::size_t>(d.getSpace().getSimpleExtentNpoints()));
  if (!v.empty()) d.read(v.data(), H5::PredType::NATIVE_DOUBLE);
  return v;
}

std::string read_string_attribute(const H5::H5Object& o, const char* name) {
  H5::Attribute a = o.openAttribute(name);
  std::string s;
  a.read(a.getStrType(), s);
  return s;
}

void expect_same_dataset(const H5::H5File& a, const H5::H5File& b, const std::string& name) {
  SCOPED_TRACE(name);
  const std::vector<double> u = read_doubles(a, name), v = read_doubles(b, name);
  ASSERT_EQ(u.size(), v.size());
  EXPECT_TRUE(u.empty() || std::memcmp(u.data(), v.data(), u.size() * sizeof(double)) == 0);
}

ResultMetadata metadata(std::size_t flush_every) {
  ResultMetadata m;
  m.case_json = "{\"name\": \"resume test\"}";
  m.code_version = "test";
  m.flush_every = flush_every;
  return m;
}

TEST(ResultWriterResume, TheResumedFileEqualsTheUninterruptedOne) {
  const Scene scene = test::small_flowing_scene();
  const fs::path reference = test::temp_path("reference.h5");
  {
    Simulation sim(scene);
    ResultWriter writer(reference.string(), metadata(1));
    Observer* obs[] = {&writer};
    ASSERT_EQ(sim.run(obs).end, RunEnd::kDuration);
    ASSERT_EQ(writer.error(), "");
  }

  const fs::path result = test::temp_path("resumed.h5");
  const fs::path checkpoint = test::temp_path("resumed.ckpt.h5");
  {
    Simulation sim(scene);
    // Samples buffered 4 at a time: the checkpoints must flush them first.
    ResultWriter writer(result.string(), metadata(4));
    StopAt stop(22000);
    PeriodicOnly sink(checkpoint, &writer, 9000, sim.steps_per_sample());
    Observer* obs[] = {&writer, &stop};
    ASSERT_EQ(sim.run(obs, stop.source.get_token(), &sink, 9000).end, RunEnd::kCancelled);
    EXPECT_EQ(sink.unflushed, 0);
    EXPECT_EQ(sink.file.last_step(), 18000u);
  }
  {
    H5::H5File f(result.string(), H5F_ACC_RDONLY);
    EXPECT_EQ(read_doubles(f, "timeseries/time").size(), 22000u / 1000 + 1);
    EXPECT_TRUE(f.nameExists("grains/final"));
  }
  {
    const SimulationState state = read_checkpoint_file(checkpoint);
    ASSERT_EQ(state.step, 18000u);
    auto writer = ResultWriter::resume(result.string(), metadata(4), state.step);
    EXPECT_EQ(writer->samples_written(), 18000u / 1000 + 1);
    Simulation sim(scene, state);
    Observer* obs[] = {writer.get()};
    ASSERT_EQ(sim.run(obs).end, RunEnd::kDuration);
    ASSERT_EQ(writer->error(), "");
  }

  H5::H5File a(reference.string(), H5F_ACC_RDONLY), b(result.string(), H5F_ACC_RDONLY);
  for (const char* name :
       {"timeseries/time", "timeseries/step", "timeseries/mean_velocity",
        "timeseries/kinetic_energy", "energy/gravity_work", "energy/kinetic_translational",
        "energy/kinetic_rotational", "energy/elastic", "energy/dissipated_normal_damping",
        "energy/dissipated_tangential_damping", "energy/dissipated_sliding", "energy/residual",
        "grains/initial", "grains/final"})
    expect_same_dataset(a, b, name);
  EXPECT_EQ(read_doubles(a, "timeseries/steps_per_second").size(),
            read_doubles(b, "timeseries/steps_per_second").size());
  EXPECT_EQ(read_doubles(b, "timeseries/time").size(), 30000u / 1000 + 1);
  EXPECT_EQ(read_string_attribute(b, "end"), "duration");
  EXPECT_EQ(read_string_attribute(b, "error"), "");
  EXPECT_EQ(read_string_attribute(b, "case"), read_string_attribute(a, "case"));
  std::uint64_t step_a = 0, step_b = 0;
  a.openDataSet("grains/final").openAttribute("step").read(H5::PredType::NATIVE_UINT64, &step_a);
  b.openDataSet("grains/final").openAttribute("step").read(H5::PredType::NATIVE_UINT64, &step_b);
  EXPECT_EQ(step_a, 30000u);
  EXPECT_EQ(step_b, 30000u);
}

TEST(ResultWriterResume, AFileMissingSamplesOfTheCheckpointIsRefused) {
  const Scene scene = test::small_flowing_scene();
  const fs::path result = test::temp_path("short.h5");
  {
    Simulation sim(scene);
    ResultWriter writer(result.string(), metadata(1));
    StopAt stop(3000);
    Observer* obs[] = {&writer, &stop};
    ASSERT_EQ(sim.run(obs, stop.source.get_token()).end, RunEnd::kCancelled);
  }
  try {
    ResultWriter::resume(result.string(), metadata(1), 6000);
    ADD_FAILURE() << "resumed a file that stops before the checkpoint";
  } catch (const ResultFileError& e) {
    std::cout << e.what() << "\n";
    EXPECT_NE(std::string(e.what()).find("holds 4 samples up to step 6000"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find(result.string()), std::string::npos) << e.what();
  }
  EXPECT_THROW(ResultWriter::resume(test::temp_path("absent.h5").string(), metadata(1), 0),
               ResultFileError);
}

}  // namespace
}  // namespace dem::io
