// SHA-256 of files (OpenSSL), to record result files in the job store and verify downloads.
#pragma once

#include <filesystem>
#include <string>

namespace dem::service {

// Lower-case hex digest of the file's bytes; throws std::runtime_error if it cannot be read.
std::string sha256_file(const std::filesystem::path& path);

}  // namespace dem::service
