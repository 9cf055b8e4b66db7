// Scale of use: many watchers of one job, watchers that leave, and a storm of bad cases.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "test_server.hpp"

namespace dem::testing {
namespace {

TEST(Scale, HundredWatchersOfOneJobEachGetEveryEventAndOneThatLeavesChangesNothing) {
  DemdProcess demd;
  auto stub = demd.stub();
  dem::v1::SubmitJobRequest submit;
  *submit.mutable_case_() = quick_case();
  dem::v1::Job job;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub->SubmitJob(&context, submit, &job).ok());
  }
  constexpr int kWatchers = 100;
  std::vector<std::vector<std::uint64_t>> sequences(kWatchers);
  std::vector<dem::v1::JobState> last_state(kWatchers);
  std::vector<grpc::StatusCode> codes(kWatchers);
  std::vector<std::thread> threads;
  for (int w = 0; w < kWatchers; ++w)
    threads.emplace_back([&, w] {
      // Separate channels: as many clients, not one multiplexed connection.
      grpc::ChannelArguments args;
      args.SetInt("grpc.channel_id", w);
      auto own = dem::v1::DemService::NewStub(grpc::CreateCustomChannel(
          demd.address(), grpc::InsecureChannelCredentials(), args));
      grpc::ClientContext context;
      // A hundred connections opened at once on a loaded two-core machine: one of them may not
      // be up when its call starts (UNAVAILABLE before any event, seen once in CI). Waiting
      // for the channel leaves what is tested, the events each watcher gets, as it was.
      context.set_wait_for_ready(true);
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
      dem::v1::WatchJobRequest request;
      request.set_name(job.name());
      auto reader = own->WatchJob(&context, request);
      dem::v1::JobEvent event;
      while (reader->Read(&event)) {
        if (event.sequence() > 0) sequences[w].push_back(event.sequence());
        if (event.has_job()) last_state[w] = event.job().state();
        // Watcher 0 hangs up after a few events.
        if (w == 0 && sequences[w].size() == 5) context.TryCancel();
      }
      codes[w] = reader->Finish().error_code();
    });
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(codes[0], grpc::StatusCode::CANCELLED);
  for (int w = 1; w < kWatchers; ++w) {
    EXPECT_EQ(codes[w], grpc::StatusCode::OK) << "watcher " << w;
    EXPECT_EQ(last_state[w], dem::v1::SUCCEEDED) << "watcher " << w;
    EXPECT_EQ(sequences[w], sequences[1]) << "watcher " << w << " saw other events";
  }
  // Every sample of the run (t = 0 and each interval), three state changes, and the live
  // profiles.
  const auto& c = submit.case_().run();
  const std::size_t samples =
      static_cast<std::size_t>(std::llround(c.duration() / c.sample_interval())) + 1;
  EXPECT_GE(sequences[1].size(), samples + 3);
}

// A random mutation of a valid case: a field set to an extreme or nonsensical value, or
// cleared, or a string made huge. Returns a description for failure messages.
std::string mutate(dem::v1::Case& c, std::mt19937_64& random) {
  const google::protobuf::Reflection* reflection = nullptr;
  google::protobuf::Message* message = &c;
  // Pick a sub-message (or the case itself).
  std::vector<google::protobuf::Message*> messages = {
      &c, c.mutable_scene(), c.mutable_run(), c.mutable_initial(),
      c.mutable_materials()->mutable_grain_grain(), c.mutable_materials()->mutable_grain_wall()};
  message = messages[random() % messages.size()];
  reflection = message->GetReflection();
  const google::protobuf::Descriptor* descriptor = message->GetDescriptor();
  const google::protobuf::FieldDescriptor* field =
      descriptor->field(static_cast<int>(random() % descriptor->field_count()));
  static const double kDoubles[] = {std::numeric_limits<double>::quiet_NaN(),
                                    std::numeric_limits<double>::infinity(),
                                    -std::numeric_limits<double>::infinity(),
                                    0.0, -0.0, -1.0, 1e-300, 1e300, 1.7e308, -1e300, 0.5, 1e-9,
                                    2.0, 1e6, 123456789.0};
  using FD = google::protobuf::FieldDescriptor;
  if (random() % 8 == 0 && !field->is_repeated() && field->has_presence()) {
    reflection->ClearField(message, field);
    return field->full_name() + " cleared";
  }
  switch (field->cpp_type()) {
    case FD::CPPTYPE_DOUBLE: {
      if (field->is_repeated()) {  // run.thread_shares: a few values, extreme or not
        reflection->ClearField(message, field);
        const int n = static_cast<int>(random() % 4);
        for (int k = 0; k < n; ++k) reflection->AddDouble(message, field, kDoubles[random() % std::size(kDoubles)]);
        return field->full_name() + " of " + std::to_string(n);
      }
      const double v = kDoubles[random() % std::size(kDoubles)];
      reflection->SetDouble(message, field, v);
      return field->full_name() + " = " + std::to_string(v);
    }
    case FD::CPPTYPE_UINT64: {
      const std::uint64_t values[] = {0, 1, UINT64_MAX, 1ull << 40, random()};
      reflection->SetUInt64(message, field, values[random() % 5]);
      return field->full_name() + " uint64";
    }
    case FD::CPPTYPE_UINT32: {
      const std::uint32_t values[] = {0, 1, UINT32_MAX, 300, 2};
      reflection->SetUInt32(message, field, values[random() % 5]);
      return field->full_name() + " uint32";
    }
    case FD::CPPTYPE_BOOL:
      reflection->SetBool(message, field, random() % 2);
      return field->full_name() + " bool";
    case FD::CPPTYPE_STRING: {
      const std::size_t sizes[] = {0, 1, 100, 1 << 20};
      std::string text(sizes[random() % 4], static_cast<char>('a' + random() % 26));
      if (random() % 2 && !text.empty()) text[0] = '\0';
      reflection->SetString(message, field, text);
      return field->full_name() + " string of " + std::to_string(text.size());
    }
    case FD::CPPTYPE_MESSAGE:
      if (field->is_repeated()) {
        // Grains: a handful, with random and extreme coordinates.
        auto* initial = static_cast<dem::v1::Initial*>(message);
        const int n = static_cast<int>(random() % 4);
        for (int k = 0; k < n; ++k) {
          dem::v1::GrainState* g = initial->add_grains();
          g->set_x(kDoubles[random() % std::size(kDoubles)]);
          g->set_y(static_cast<double>(random() % 8));
          g->set_z(kDoubles[random() % std::size(kDoubles)]);
          if (random() % 2) g->set_diameter(kDoubles[random() % std::size(kDoubles)]);
        }
        return field->full_name() + " grains";
      }
      reflection->ClearField(message, field);
      return field->full_name() + " message cleared";
    default:
      return "nothing";
  }
}

TEST(Scale, ThousandMutatedCasesAreEachAcceptedOrRefusedAsInvalidAndTheServerSurvives) {
  // Accepted cases are cancelled at once; limits keep an accepted one from costing much.
  DemdProcess demd({"--max-grains", "3000", "--max-duration", "50"});
  auto stub = demd.stub();
  std::mt19937_64 random(20261213);
  int accepted = 0, refused = 0;
  for (int k = 0; k < 1000; ++k) {
    dem::v1::Case c = quick_case();
    std::string what;
    const int mutations = 1 + static_cast<int>(random() % 3);
    for (int m = 0; m < mutations; ++m) what += mutate(c, random) + "; ";
    dem::v1::SubmitJobRequest request;
    *request.mutable_case_() = c;
    dem::v1::Job job;
    grpc::ClientContext context;
    const grpc::Status status = stub->SubmitJob(&context, request, &job);
    if (status.ok()) {
      ++accepted;
      grpc::ClientContext cancel_context;
      dem::v1::CancelJobRequest cancel;
      cancel.set_name(job.name());
      dem::v1::Job cancelled;
      ASSERT_TRUE(stub->CancelJob(&cancel_context, cancel, &cancelled).ok());
    } else {
      ++refused;
      ASSERT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT)
          << what << ": " << status.error_message();
      // The message names a field (a dotted path) or at least says what is wrong.
      EXPECT_FALSE(status.error_message().empty()) << what;
    }
  }
  std::printf("mutated cases: %d accepted, %d refused\n", accepted, refused);
  EXPECT_GT(refused, 100);
  EXPECT_GT(accepted, 10);
  // Still alive and answering.
  grpc::ClientContext context;
  dem::v1::ListJobsRequest request;
  dem::v1::ListJobsResponse response;
  EXPECT_TRUE(stub->ListJobs(&context, request, &response).ok());
}

}  // namespace
}  // namespace dem::testing
