#include "dem/service/executor.hpp"

#include <algorithm>

namespace dem::service {

LocalExecutor::LocalExecutor(std::size_t slots) : running_(std::max<std::size_t>(slots, 1)) {
  for (std::size_t s = 0; s < running_.size(); ++s) workers_.emplace_back([this, s] { work(s); });
}

LocalExecutor::~LocalExecutor() { shutdown(); }

void LocalExecutor::post(std::string id, Task task) {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    queue_.push_back({std::move(id), std::move(task)});
  }
  wake_.notify_one();
}

bool LocalExecutor::cancel(const std::string& id) {
  std::lock_guard lock(mutex_);
  const auto queued = std::find_if(queue_.begin(), queue_.end(),
                                   [&](const Entry& e) { return e.id == id; });
  if (queued != queue_.end()) {
    queue_.erase(queued);
    return true;
  }
  for (Running& r : running_) {
    if (r.id == id) {
      r.stop.request_stop();
      return true;
    }
  }
  return false;
}

void LocalExecutor::shutdown() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_ && workers_.empty()) return;
    stopping_ = true;
    queue_.clear();
    for (Running& r : running_)
      if (!r.id.empty()) r.stop.request_stop();
  }
  wake_.notify_all();
  for (std::jthread& w : workers_)
    if (w.joinable()) w.join();
  workers_.clear();
}

void LocalExecutor::work(std::size_t slot) {
  for (;;) {
    Entry entry;
    std::stop_token token;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || !queue_.empty(); });
      if (stopping_) return;
      entry = std::move(queue_.front());
      queue_.pop_front();
      running_[slot].id = entry.id;
      running_[slot].stop = std::stop_source();
      token = running_[slot].stop.get_token();
    }
    entry.task(token);
    std::lock_guard lock(mutex_);
    running_[slot].id.clear();
  }
}

}  // namespace dem::service
