#include "dem/service/executor.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <latch>
#include <thread>

namespace dem::service {
namespace {

using namespace std::chrono_literals;

TEST(LocalExecutor, RunsAtMostSlotsTasksAtOnceInOrder) {
  LocalExecutor executor(2);
  std::atomic<int> running{0}, peak{0};
  std::mutex order_mutex;
  std::vector<int> order;
  std::latch done(6);
  for (int k = 0; k < 6; ++k)
    executor.post("t" + std::to_string(k), [&, k](std::stop_token) {
      {
        std::lock_guard lock(order_mutex);
        order.push_back(k);
      }
      const int now = ++running;
      int seen = peak.load();
      while (now > seen && !peak.compare_exchange_weak(seen, now)) {
      }
      std::this_thread::sleep_for(20ms);
      --running;
      done.count_down();
    });
  done.wait();
  EXPECT_EQ(peak.load(), 2);
  // FIFO: task k starts no later than task k + 2.
  for (std::size_t i = 0; i < order.size(); ++i)
    EXPECT_LE(std::abs(order[i] - static_cast<int>(i)), 1);
}

TEST(LocalExecutor, CancelDropsAQueuedTaskAndStopsARunningOne) {
  LocalExecutor executor(1);
  std::latch started(1);
  std::atomic<bool> stopped{false}, second_ran{false};
  executor.post("long", [&](std::stop_token stop) {
    started.count_down();
    while (!stop.stop_requested()) std::this_thread::sleep_for(1ms);
    stopped = true;
  });
  executor.post("queued", [&](std::stop_token) { second_ran = true; });
  started.wait();
  EXPECT_TRUE(executor.cancel("queued"));
  EXPECT_TRUE(executor.cancel("long"));
  EXPECT_FALSE(executor.cancel("never-posted"));
  executor.shutdown();
  EXPECT_TRUE(stopped);
  EXPECT_FALSE(second_ran);
}

TEST(LocalExecutor, ShutdownStopsRunningTasks) {
  auto executor = std::make_unique<LocalExecutor>(1);
  std::latch started(1);
  std::atomic<bool> stopped{false};
  executor->post("long", [&](std::stop_token stop) {
    started.count_down();
    while (!stop.stop_requested()) std::this_thread::sleep_for(1ms);
    stopped = true;
  });
  started.wait();
  executor.reset();
  EXPECT_TRUE(stopped);
}

}  // namespace
}  // namespace dem::service
