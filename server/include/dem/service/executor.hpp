// Where a job's work runs. The job manager hands a task to an Executor and never runs
// simulations on an RPC thread; a local pool is the first backend, a cluster one comes later.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <functional>
#include <mutex>
#include <stop_token>
#include <thread>
#include <vector>

namespace dem::service {

// A unit of work. It receives a stop token that is requested on cancellation or shutdown; a
// task that observes it must return promptly (the engine checks it between chunks of steps).
using Task = std::function<void(std::stop_token)>;

class Executor {
 public:
  virtual ~Executor() = default;
  // Queues a task under an id, FIFO.
  virtual void post(std::string id, Task task) = 0;
  // A queued task is dropped without running (the caller records the cancellation itself);
  // a running one has its stop token requested. Returns false if the id is neither queued nor
  // running (it has finished, or never was).
  virtual bool cancel(const std::string& id) = 0;
  // Stops taking tasks, requests every running task to stop, and waits for them.
  virtual void shutdown() = 0;
};

// A fixed number of slots, each a thread running one task at a time, FIFO.
class LocalExecutor final : public Executor {
 public:
  explicit LocalExecutor(std::size_t slots);
  ~LocalExecutor() override;

  void post(std::string id, Task task) override;
  bool cancel(const std::string& id) override;
  void shutdown() override;

  std::size_t slots() const { return workers_.size(); }

 private:
  struct Entry {
    std::string id;
    Task task;
  };
  struct Running {
    std::string id;
    std::stop_source stop;
  };
  void work(std::size_t slot);

  std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Entry> queue_;
  std::vector<Running> running_;  // one per slot; id empty when idle
  bool stopping_ = false;
  std::vector<std::jthread> workers_;
};

}  // namespace dem::service
