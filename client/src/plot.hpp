// demctl plot: the figures of result files and of sweeps, drawn by the project's matplotlib
// scripts (scripts/plot_*.py) under the system's Python, which has Debian's python3-h5py,
// python3-numpy and python3-matplotlib.
#pragma once

#include <string>
#include <vector>

namespace demctl {

struct PlotOptions {
  std::vector<std::string> results;  // result files
  std::string sweep;                 // a sweep's summary.csv
  std::string output;                // prefix (one file, sweep) or PNG (several files)
  double width = 0;                  // sweep: only this gap (0: all)
  std::string velocity = "window";   // sweep: V_L from the window mean or the fit ("fit")
};

int run_plot(const PlotOptions& options);

// demctl final-state: the last state of a run (/grains/final, or /grains/initial with
// `initial`) as a positions file, to start another run from it ([initial] positions).
// Writes RESULT.xdmf beside a result file that has grain snapshots (/snapshots, then
// /grains/final), so that ParaView opens them as a time series of points with their velocity,
// spin and diameter. Returns the sidecar's path, or empty if the file has no grain states.
std::string write_xdmf_sidecar(const std::string& result);

int write_final_state(const std::string& result, const std::string& output, bool initial);

}  // namespace demctl
