#include "test_server.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "dem/service/case.hpp"

extern char** environ;

namespace dem::testing {
namespace {

// A port the kernel just gave out and released: free unless another process races for it.
int free_loopback_port() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  if (bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0)
    throw std::runtime_error("cannot bind a loopback socket");
  socklen_t length = sizeof address;
  getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length);
  close(fd);
  return ntohs(address.sin_port);
}

std::vector<char*> c_strings(std::vector<std::string>& strings) {
  std::vector<char*> pointers;
  for (std::string& s : strings) pointers.push_back(s.data());
  pointers.push_back(nullptr);
  return pointers;
}

}  // namespace

std::filesystem::path make_temp_dir(const std::string& prefix) {
  std::string templ = (std::filesystem::temp_directory_path() / (prefix + "-XXXXXX")).string();
  if (!mkdtemp(templ.data())) throw std::runtime_error("mkdtemp failed");
  return templ;
}

DemdProcess::DemdProcess(std::vector<std::string> extra_args, std::filesystem::path data_dir,
                         std::filesystem::path tls_ca)
    : data_dir_(std::move(data_dir)) {
  if (data_dir_.empty()) {
    data_dir_ = make_temp_dir("demd-test");
    owns_data_dir_ = true;
  }
  address_ = "127.0.0.1:" + std::to_string(free_loopback_port());
  std::vector<std::string> args = {DEMD_PATH, "--listen", address_, "--data", data_dir_.string()};
  args.insert(args.end(), extra_args.begin(), extra_args.end());
  const std::string log = (data_dir_ / "demd.log").string();
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log.c_str(),
                                   O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  std::vector<char*> argv = c_strings(args);
  if (posix_spawn(&pid_, DEMD_PATH, &actions, nullptr, argv.data(), environ) != 0)
    throw std::runtime_error("cannot start " + std::string(DEMD_PATH));
  posix_spawn_file_actions_destroy(&actions);
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!tls_ca.empty()) {
    std::ifstream in(tls_ca);
    std::stringstream pem;
    pem << in.rdbuf();
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = pem.str();
    credentials = grpc::SslCredentials(ssl);
  }
  auto channel = grpc::CreateChannel(address_, credentials);
  if (!channel->WaitForConnected(std::chrono::system_clock::now() + std::chrono::seconds(20))) {
    stop();
    throw std::runtime_error("demd did not come up on " + address_ + ": " + this->log());
  }
}

std::string DemdProcess::log() const {
  std::ifstream in(data_dir_ / "demd.log");
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

DemdProcess::~DemdProcess() {
  stop();
  std::error_code ec;
  if (owns_data_dir_) std::filesystem::remove_all(data_dir_, ec);
}

std::unique_ptr<dem::v1::DemService::Stub> DemdProcess::stub() const {
  return dem::v1::DemService::NewStub(
      grpc::CreateChannel(address_, grpc::InsecureChannelCredentials()));
}

int DemdProcess::stop(int signal) {
  if (pid_ <= 0) return -1;
  kill(pid_, signal);
  int status = 0;
  waitpid(pid_, &status, 0);
  pid_ = -1;
  return status;
}

ProcessResult run_process(const std::vector<std::string>& argv_in,
                          const std::vector<std::string>& extra_env) {
  const std::filesystem::path out = make_temp_dir("demctl-out") / "output.txt";
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, out.c_str(),
                                   O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  std::vector<std::string> args = argv_in;
  std::vector<char*> argv = c_strings(args);
  std::vector<std::string> env;
  for (char** e = environ; *e; ++e) env.emplace_back(*e);
  env.insert(env.end(), extra_env.begin(), extra_env.end());
  std::vector<char*> envp = c_strings(env);
  pid_t pid = -1;
  ProcessResult result;
  if (posix_spawn(&pid, args[0].c_str(), &actions, nullptr, argv.data(), envp.data()) != 0)
    return result;
  posix_spawn_file_actions_destroy(&actions);
  int status = 0;
  waitpid(pid, &status, 0);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  std::ifstream in(out);
  std::stringstream text;
  text << in.rdbuf();
  result.output = text.str();
  std::error_code ec;
  std::filesystem::remove_all(out.parent_path(), ec);
  return result;
}

dem::v1::Case quick_case() {
  return dem::service::load_case_file(std::filesystem::path(EXAMPLES_DIR) / "quick.toml");
}

}  // namespace dem::testing
