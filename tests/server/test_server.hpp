// Starts the real demd binary on a free loopback port in a temporary data folder, for the
// end-to-end tests, and stops it (SIGTERM) at the end.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "dem/v1/dem.grpc.pb.h"

namespace dem::testing {

std::filesystem::path make_temp_dir(const std::string& prefix);

class DemdProcess {
 public:
  // With `data_dir` empty, a fresh temporary folder that the destructor removes; otherwise
  // that folder, kept (a restart on the folder of a killed server).
  // `tls_ca`: the server speaks TLS with a certificate of this CA (for the start-up check).
  explicit DemdProcess(std::vector<std::string> extra_args = {},
                       std::filesystem::path data_dir = {}, std::filesystem::path tls_ca = {});
  ~DemdProcess();
  const std::string& address() const { return address_; }
  const std::filesystem::path& data_dir() const { return data_dir_; }
  std::unique_ptr<dem::v1::DemService::Stub> stub() const;  // plaintext
  // Sends SIGTERM (or another signal) and waits; returns the status as from waitpid.
  int stop(int signal = 15);
  // The server's log so far.
  std::string log() const;

 private:
  pid_t pid_ = -1;
  std::string address_;
  std::filesystem::path data_dir_;
  bool owns_data_dir_ = false;
};

// Runs a program to its end; returns its exit code (or 128 + signal), output captured.
struct ProcessResult {
  int exit_code = -1;
  std::string output;  // stdout and stderr together
};
ProcessResult run_process(const std::vector<std::string>& argv,
                          const std::vector<std::string>& extra_env = {});

// The quick example case, loaded as demctl loads it.
dem::v1::Case quick_case();

}  // namespace dem::testing
