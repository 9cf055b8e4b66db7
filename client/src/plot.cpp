#include "plot.hpp"

#include <sys/wait.h>
#include <unistd.h>

#include <H5Cpp.h>

#include <cstdlib>
#include <filesystem>
#include <algorithm>
#include <fstream>
#include <sstream>

#include "dem/state_io.hpp"

#include "client.hpp"

namespace demctl {
namespace {

namespace fs = std::filesystem;

// Where the plotting scripts are: $DEM_SCRIPTS_DIR, the installed share/dem beside the
// program, or the source tree this demctl was built from.
fs::path script(const std::string& name) {
  std::vector<fs::path> places;
  if (const char* env = std::getenv("DEM_SCRIPTS_DIR")) places.emplace_back(env);
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) places.push_back(self.parent_path().parent_path() / "share" / "dem");
  places.emplace_back(DEM_SOURCE_SCRIPTS_DIR);
  for (const fs::path& place : places)
    if (fs::exists(place / name)) return place / name;
  throw CommandError{kExitSoftware, "cannot find " + name +
                                        " (set DEM_SCRIPTS_DIR to the project's scripts folder)"};
}

// Runs /usr/bin/python3 SCRIPT ARGS..., its output passing through; returns its exit code.
int python(const fs::path& program, std::vector<std::string> args) {
  const char* interpreter = "/usr/bin/python3";
  if (access(interpreter, X_OK) != 0)
    throw CommandError{kExitUnavailable, "plotting needs /usr/bin/python3 with python3-h5py, "
                                         "python3-numpy and python3-matplotlib (scripts/setup.sh)"};
  args.insert(args.begin(), program.string());
  args.insert(args.begin(), interpreter);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = fork();
  if (pid == 0) {
    execv(interpreter, argv.data());
    _exit(127);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

int run_plot(const PlotOptions& o) {
  if (o.sweep.empty() == o.results.empty())
    throw CommandError{kExitUsage, "plot: give result files, or --sweep SUMMARY.csv"};
  for (const std::string& file : o.results)
    if (!fs::exists(file)) throw CommandError{kExitNoInput, "plot: no file " + file};
  int code = 0;
  if (!o.sweep.empty()) {
    if (!fs::exists(o.sweep)) throw CommandError{kExitNoInput, "plot: no file " + o.sweep};
    std::vector<std::string> args = {o.sweep};
    if (!o.output.empty()) args.insert(args.end(), {"-o", o.output});
    if (o.width > 0) args.insert(args.end(), {"--width", std::to_string(o.width)});
    args.insert(args.end(), {"--velocity", o.velocity});
    code = python(script("plot_sweep.py"), args);
  } else if (o.results.size() == 1) {
    std::vector<std::string> args = {o.results[0]};
    if (!o.output.empty()) args.insert(args.end(), {"-o", o.output});
    code = python(script("plot_result.py"), args);
  } else {
    // Several cases: their profiles on one axes, and each case's own figures beside it (in
    // the folder of the -o prefix, named after the case), never beside the result files: their
    // folder may be one that only its sweep writes.
    std::vector<std::string> args = o.results;
    const std::string output = o.output.empty() ? "profiles.png" : o.output + "_profiles.png";
    args.insert(args.end(), {"-o", output});
    code = python(script("plot_profiles.py"), args);
    const fs::path folder = fs::path(output).parent_path();
    for (const std::string& file : o.results)
      code = std::max(code, python(script("plot_result.py"),
                                   {file, "-o", (folder / fs::path(file).stem()).string()}));
  }
  return code == 0 ? 0 : kExitSoftware;
}

namespace {

// One grid of the temporal collection: columns of an N x 10 dataset through hyperslabs.
void xdmf_grid(std::ostream& out, const std::string& file, const std::string& dataset,
               const std::string& name, double time, hsize_t n) {
  const auto columns = [&](int first, int count) {
    std::ostringstream s;
    s << "<DataItem ItemType=\"HyperSlab\" Dimensions=\"" << n << " " << count
      << "\" Type=\"HyperSlab\"><DataItem Dimensions=\"3 2\" Format=\"XML\">0 " << first
      << " 1 1 " << n << " " << count << "</DataItem><DataItem Dimensions=\"" << n
      << " 10\" NumberType=\"Float\" Precision=\"8\" Format=\"HDF\">" << file << ":"
      << dataset << "</DataItem></DataItem>";
    return s.str();
  };
  out << "   <Grid Name=\"" << name << "\" GridType=\"Uniform\">\n"
      << "    <Time Value=\"" << time << "\"/>\n"
      << "    <Topology TopologyType=\"Polyvertex\" NumberOfElements=\"" << n
      << "\" NodesPerElement=\"1\"/>\n"
      << "    <Geometry GeometryType=\"XYZ\">" << columns(0, 3) << "</Geometry>\n"
      << "    <Attribute Name=\"velocity\" AttributeType=\"Vector\" Center=\"Node\">"
      << columns(3, 3) << "</Attribute>\n"
      << "    <Attribute Name=\"spin\" AttributeType=\"Vector\" Center=\"Node\">"
      << columns(6, 3) << "</Attribute>\n"
      << "    <Attribute Name=\"diameter\" AttributeType=\"Scalar\" Center=\"Node\">"
      << columns(9, 1) << "</Attribute>\n"
      << "   </Grid>\n";
}

}  // namespace

std::string write_xdmf_sidecar(const std::string& result) {
  struct State {
    std::string dataset, name;
    double time;
    hsize_t n;
  };
  std::vector<State> states;
  try {
    H5::Exception::dontPrint();
    H5::H5File file(result, H5F_ACC_RDONLY);
    const auto add = [&](const std::string& dataset, const std::string& name) {
      const H5::DataSet d = file.openDataSet(dataset);
      hsize_t dims[2] = {0, 0};
      if (d.getSpace().getSimpleExtentNdims() != 2) return;
      d.getSpace().getSimpleExtentDims(dims);
      if (dims[1] != 10 || dims[0] == 0) return;
      double time = 0;
      if (d.attrExists("time")) d.openAttribute("time").read(H5::PredType::NATIVE_DOUBLE, &time);
      states.push_back({dataset, name, time, dims[0]});
    };
    if (file.nameExists("snapshots")) {
      H5::Group group = file.openGroup("snapshots");
      for (hsize_t k = 0; k < group.getNumObjs(); ++k) {
        const std::string name = group.getObjnameByIdx(k);
        add("/snapshots/" + name, name);
      }
    }
    if (file.nameExists("grains/final")) add("/grains/final", "final");
  } catch (const H5::Exception&) {
    return {};
  }
  if (states.empty()) return {};
  std::stable_sort(states.begin(), states.end(),
                   [](const State& a, const State& b) { return a.time < b.time; });
  const fs::path sidecar = fs::path(result).replace_extension(".xdmf");
  std::ofstream out(sidecar);
  // The HDF5 file is named relative to the sidecar: the two travel together.
  const std::string file = fs::path(result).filename().string();
  out << "<?xml version=\"1.0\" ?>\n<Xdmf Version=\"3.0\">\n <Domain>\n"
      << "  <Grid Name=\"grains\" GridType=\"Collection\" CollectionType=\"Temporal\">\n";
  out.precision(17);
  for (const State& s : states) xdmf_grid(out, file, s.dataset, s.name, s.time, s.n);
  out << "  </Grid>\n </Domain>\n</Xdmf>\n";
  return out ? sidecar.string() : std::string();
}

int write_final_state(const std::string& result, const std::string& output, bool initial) {
  if (!fs::exists(result)) throw CommandError{kExitNoInput, "final-state: no file " + result};
  const char* dataset = initial ? "/grains/initial" : "/grains/final";
  std::vector<dem::GrainInit> grains;
  try {
    H5::Exception::dontPrint();
    H5::H5File file(result, H5F_ACC_RDONLY);
    if (!file.nameExists(dataset))
      throw CommandError{kExitDataError, result + " has no " + dataset +
                                             (initial ? "" : " (the run has not ended)")};
    const H5::DataSet d = file.openDataSet(dataset);
    hsize_t dims[2] = {0, 0};
    if (d.getSpace().getSimpleExtentNdims() != 2 ||
        (d.getSpace().getSimpleExtentDims(dims), dims[1] != 10))
      throw CommandError{kExitDataError, std::string(dataset) + " of " + result +
                                             " is not N x 10 (x y z vx vy vz wx wy wz diameter)"};
    std::vector<double> rows(dims[0] * dims[1]);
    if (!rows.empty()) d.read(rows.data(), H5::PredType::NATIVE_DOUBLE);
    for (hsize_t k = 0; k < dims[0]; ++k) {
      const double* r = &rows[k * 10];
      dem::GrainInit g;
      g.position = {r[0], r[1], r[2]};
      g.velocity = {r[3], r[4], r[5]};
      g.spin = {r[6], r[7], r[8]};
      g.diameter = r[9];
      grains.push_back(g);
    }
  } catch (const H5::Exception& e) {
    throw CommandError{kExitDataError, "final-state: cannot read " + result + ": " +
                                           e.getDetailMsg()};
  }
  std::ofstream out(output);
  if (!out) throw CommandError{kExitCantCreate, "final-state: cannot write " + output};
  dem::write_grain_states(out, grains);
  if (!out) throw CommandError{kExitCantCreate, "final-state: cannot write " + output};
  std::printf("%s: %zu grains from %s%s\n", output.c_str(), grains.size(), result.c_str(),
              dataset);
  return 0;
}

}  // namespace demctl
