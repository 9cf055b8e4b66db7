// Grain state files: the columns, comments, errors with line numbers, round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "dem/state_io.hpp"

namespace dem {
namespace {

std::vector<GrainInit> read(const std::string& text) {
  std::istringstream in(text);
  return read_grain_states(in);
}

TEST(StateIo, ThreeColumnsArePositionsAtRest) {
  const auto g = read("1 2 3\n4.5 5.5 6.5\n");
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[1].position, Vec3(4.5, 5.5, 6.5));
  EXPECT_EQ(g[1].velocity, Vec3::Zero());
  EXPECT_EQ(g[1].spin, Vec3::Zero());
  EXPECT_EQ(g[1].diameter, 1.0);
}

TEST(StateIo, SixColumnsAddVelocities) {
  const auto g = read("1 2 3 -1 0.5 2e-3\n");
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].velocity, Vec3(-1, 0.5, 2e-3));
  EXPECT_EQ(g[0].spin, Vec3::Zero());
}

TEST(StateIo, NineColumnsAddSpins) {
  const auto g = read("1 2 3 4 5 6 7 8 9\n");
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].spin, Vec3(7, 8, 9));
  EXPECT_EQ(g[0].diameter, 1.0);
}

TEST(StateIo, TenColumnsAddTheDiameter) {
  const auto g = read("1 2 3 4 5 6 7 8 9 1.05\n");
  ASSERT_EQ(g.size(), 1u);
  EXPECT_EQ(g[0].diameter, 1.05);
}

TEST(StateIo, CommentsAndBlankLinesAreSkipped) {
  const auto g = read("# header\n\n   \n1 2 3 # trailing comment\n\t# indented comment\n4 5 6\n");
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[0].position, Vec3(1, 2, 3));
  EXPECT_EQ(g[1].position, Vec3(4, 5, 6));
}

TEST(StateIo, MixedColumnCountsPerLine) {
  const auto g = read("1 2 3\n1 2 3 4 5 6\n");
  ASSERT_EQ(g.size(), 2u);
  EXPECT_EQ(g[1].velocity, Vec3(4, 5, 6));
}

// Each bad line must be refused with its own line number.
void expect_refused_at(const std::string& text, std::size_t line) {
  try {
    read(text);
    ADD_FAILURE() << "accepted: " << text;
  } catch (const StateFileError& e) {
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_NE(std::string(e.what()).find("line " + std::to_string(line)), std::string::npos)
        << e.what();
  }
}

TEST(StateIo, WrongColumnCountIsRefusedWithItsLineNumber) {
  expect_refused_at("# ok\n1 2 3\n1 2 3 4\n", 3);
  expect_refused_at("1 2\n", 1);
  expect_refused_at("1 2 3 4 5 6 7 8 9 1 11\n", 1);
}

TEST(StateIo, NonNumbersAreRefusedWithTheirLineNumber) {
  expect_refused_at("1 2 3\n\n1 2 x\n", 3);
  expect_refused_at("1 2 3abc\n", 1);
  expect_refused_at("1 2 3,\n", 1);
}

TEST(StateIo, NonFiniteValuesAreRefused) {
  expect_refused_at("1 2 nan\n", 1);
  expect_refused_at("1 2 3\ninf 2 3\n", 2);
}

TEST(StateIo, NonPositiveDiameterIsRefused) {
  expect_refused_at("1 2 3 0 0 0 0 0 0 0\n", 1);
  expect_refused_at("1 2 3 0 0 0 0 0 0 -1\n", 1);
}

TEST(StateIo, WriteThenReadRoundTripsBitForBit) {
  std::vector<GrainInit> grains(3);
  grains[0].position = Vec3(0.1, 1.0 / 3.0, std::sqrt(2.0));
  grains[0].velocity = Vec3(-1e-17, 12345.678901234567, -0.0);
  grains[0].spin = Vec3(std::nextafter(1.0, 2.0), 5e-300, -7.25);
  grains[1].diameter = 0.9;
  grains[2].position = Vec3(19.999999999999996, 33.5, 1e6);
  grains[2].diameter = 1.1;
  std::stringstream buffer;
  write_grain_states(buffer, grains);
  const auto back = read_grain_states(buffer);
  ASSERT_EQ(back.size(), grains.size());
  for (std::size_t i = 0; i < grains.size(); ++i) {
    EXPECT_EQ(back[i].position, grains[i].position) << i;
    EXPECT_EQ(back[i].velocity, grains[i].velocity) << i;
    EXPECT_EQ(back[i].spin, grains[i].spin) << i;
    EXPECT_EQ(back[i].diameter, grains[i].diameter) << i;
  }
}

TEST(StateIo, MissingFileIsAnError) {
  EXPECT_THROW(read_grain_states_file("/nonexistent/dir/grains.txt"), std::runtime_error);
}

}  // namespace
}  // namespace dem
