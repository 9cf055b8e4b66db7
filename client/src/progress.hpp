// How demctl shows a job as it runs: an updating line on a terminal, plain lines otherwise,
// JSON lines (the protobuf JSON of each JobEvent) with --json.
#pragma once

#include <cstdio>
#include <string>

#include "dem/v1/dem.pb.h"

namespace demctl {

enum class OutputMode { kTerminal, kLines, kJson };

// kTerminal when stdout is a terminal, else kLines; kJson when asked.
OutputMode output_mode(bool json);

class ProgressDisplay {
 public:
  // `replaying`: the stream replays the log from its start, so its leading snapshot (sequence
  // 0) says nothing the log will not say, in order; it is shown only when resuming.
  ProgressDisplay(OutputMode mode, bool replaying, std::FILE* out = stdout)
      : mode_(mode), replaying_(replaying), out_(out) {}
  void event(const dem::v1::JobEvent& event);
  // Ends an updating line so that what follows starts on its own line.
  void finish();

 private:
  void sample(const dem::v1::Sample& s);
  void profiles(const dem::v1::Profiles& p);
  OutputMode mode_;
  bool replaying_;
  std::FILE* out_;
  bool line_open_ = false;
  dem::v1::JobState last_state_ = dem::v1::JOB_STATE_UNSPECIFIED;
  std::string last_executor_state_;  // a line is printed when it or the state changes
};

std::string to_json(const google::protobuf::Message& message);
// "12 s", "3 min 20 s", "2 h 05 min".
std::string format_duration(double seconds);

}  // namespace demctl
