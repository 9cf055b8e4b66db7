// Checkpoint files: round trip of every number, refusal (with the file's name and the reason)
// of missing, truncated, corrupt and foreign files and of a checkpoint of another case, and the
// atomic replacement (a leftover .tmp of a crashed write breaks nothing).
#include "dem/io/checkpoint_file.hpp"

#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

#include "dem/simulation.hpp"
#include "io_test_util.hpp"

namespace dem::io {
namespace {

namespace fs = std::filesystem;

SimulationState some_state() {
  Simulation sim(test::small_flowing_scene());
  sim.step(20000);  // landed: contacts, springs, rebuilds
  return sim.checkpoint();
}

void expect_refused(const fs::path& file, const std::string& part) {
  try {
    read_checkpoint_file(file);
    ADD_FAILURE() << "read " << file << " without complaint";
  } catch (const CheckpointFileError& e) {
    std::cout << e.what() << "\n";
    const std::string what = e.what();
    EXPECT_NE(what.find(file.string()), std::string::npos) << what;
    EXPECT_NE(what.find(part), std::string::npos) << what;
  }
}

TEST(CheckpointFile, RoundTripKeepsEveryNumber) {
  SimulationState a = some_state();
  ASSERT_GT(a.spring_i.size(), 0u);
  a.observers["profile_vx"] = {0.5, -0.0, 1e-300};
  a.observers["empty"] = {};
  const fs::path file = test::temp_path("round_trip.h5");
  write_checkpoint_file(file, a);
  EXPECT_FALSE(fs::exists(file.string() + ".tmp"));
  const SimulationState b = read_checkpoint_file(file);
  // The checksum covers every field, by bytes.
  EXPECT_EQ(state_checksum(a), state_checksum(b));
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.scene.hash, b.scene.hash);
  EXPECT_EQ(a.spring_i, b.spring_i);
  EXPECT_EQ(a.x, b.x);
  EXPECT_EQ(a.wall_spring_z, b.wall_spring_z);
  EXPECT_EQ(a.observers, b.observers);
  EXPECT_EQ(std::memcmp(&a.gravity_work, &b.gravity_work, sizeof(double)), 0);
  // And it resumes.
  EXPECT_NO_THROW(Simulation(test::small_flowing_scene(), b));
}

TEST(CheckpointFile, MissingTruncatedForeignAndCorruptFilesAreRefused) {
  const fs::path file = test::temp_path("good.h5");
  write_checkpoint_file(file, some_state());
  const auto size = fs::file_size(file);

  expect_refused(test::temp_path("none.h5"), "no such file");

  const fs::path truncated = test::temp_path("truncated.h5");
  fs::copy_file(file, truncated, fs::copy_options::overwrite_existing);
  fs::resize_file(truncated, size / 2);
  expect_refused(truncated, "truncated or corrupt");

  const fs::path text = test::temp_path("text.h5");
  std::ofstream(text) << "not a checkpoint\n";
  expect_refused(text, "not an HDF5 file");

  // An HDF5 file, but not a checkpoint (a result file, say).
  const fs::path other = test::temp_path("other.h5");
  { H5::H5File f(other.string(), H5F_ACC_TRUNC); }
  expect_refused(other, "not a checkpoint");

  // One number changed inside a dataset: HDF5 reads it fine, the checksum does not match.
  const fs::path corrupt = test::temp_path("corrupt.h5");
  fs::copy_file(file, corrupt, fs::copy_options::overwrite_existing);
  {
    H5::H5File f(corrupt.string(), H5F_ACC_RDWR);
    H5::DataSet d = f.openDataSet("grains/vx");
    std::vector<double> v(static_cast<std::size_t>(d.getSpace().getSimpleExtentNpoints()));
    d.read(v.data(), H5::PredType::NATIVE_DOUBLE);
    v[17] = std::nextafter(v[17], 1e300);
    d.write(v.data(), H5::PredType::NATIVE_DOUBLE);
  }
  expect_refused(corrupt, "checksum");

  // A dataset gone.
  const fs::path partial = test::temp_path("partial.h5");
  fs::copy_file(file, partial, fs::copy_options::overwrite_existing);
  {
    H5::H5File f(partial.string(), H5F_ACC_RDWR);
    f.unlink("springs/wall_y");
  }
  expect_refused(partial, "dataset /springs/wall_y missing");
}

TEST(CheckpointFile, ACheckpointOfAnotherSceneIsRefused) {
  const fs::path file = test::temp_path("scene.h5");
  write_checkpoint_file(file, some_state());
  const SimulationState state = read_checkpoint_file(file);
  Scene other = test::small_flowing_scene();
  other.inclination = 25 * std::numbers::pi / 180;
  try {
    Simulation sim(other, state);
    ADD_FAILURE() << "resumed a checkpoint of another scene";
  } catch (const SimulationError& e) {
    std::cout << e.what() << "\n";
    EXPECT_NE(std::string(e.what()).find("inclination (deg) 30 in the checkpoint, 25"),
              std::string::npos)
        << e.what();
  }
}

TEST(CheckpointFile, ALeftoverTmpOfACrashedWriteBreaksNothing) {
  const fs::path file = test::temp_path("atomic.h5");
  const fs::path tmp = file.string() + ".tmp";
  const SimulationState a = some_state();
  write_checkpoint_file(file, a);
  // A crash in the middle of the next write leaves a torn .tmp beside the good checkpoint.
  std::ofstream(tmp, std::ios::binary) << std::string(1000, '\x89') << "HDF";
  const SimulationState read = read_checkpoint_file(file);
  EXPECT_EQ(state_checksum(read), state_checksum(a));
  // The next write replaces the leftover and then the checkpoint.
  SimulationState b = a;
  b.step += 1;
  write_checkpoint_file(file, b);
  EXPECT_FALSE(fs::exists(tmp));
  EXPECT_EQ(read_checkpoint_file(file).step, a.step + 1);
}

TEST(CheckpointFile, ASinkKeepsItsErrorInsteadOfThrowing) {
  CheckpointFileSink sink(test::temp_path("no_such_folder") / "x" / "ck.h5");
  EXPECT_NO_THROW(sink.write(some_state()));
  EXPECT_EQ(sink.written(), 0u);
  EXPECT_NE(sink.error().find("ck.h5.tmp"), std::string::npos) << sink.error();
  CheckpointFileSink good(test::temp_path("sink.h5"));
  good.write(some_state());
  EXPECT_EQ(good.written(), 1u);
  EXPECT_EQ(good.last_step(), 20000u);
  EXPECT_EQ(good.error(), "");
}

}  // namespace
}  // namespace dem::io
