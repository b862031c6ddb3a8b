#include "racer/core/worker_pool.h"

#include <algorithm>
#include <stdexcept>

namespace racer::core {

namespace {

/// Polls `done` until it holds or `spin` has passed; true if it holds.
template <typename Done>
bool spinUntil(std::chrono::microseconds spin, Done done) {
  if (spin.count() <= 0) return done();
  const auto until = std::chrono::steady_clock::now() + spin;
  for (int k = 0;; ++k) {
    if (done()) return true;
    if ((k & 63) == 63 && std::chrono::steady_clock::now() > until) return false;
  }
}

}  // namespace

WorkerPool::WorkerPool(int threads, std::chrono::microseconds spin) : spin_(spin) {
  if (threads < 1) throw std::invalid_argument("WorkerPool: threads must be >= 1");
  workers_.reserve(threads - 1);
  for (int i = 1; i < threads; ++i) workers_.emplace_back([this, i] { workerLoop(i); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (std::thread& t : workers_) t.join();
}

void WorkerPool::drain(int slot) {
  // Called with the job in place and this thread counted in busy_ (or as the caller of run()),
  // so the job cannot be reset while it runs; indices are taken without the lock.
  const std::function<void(int, int)>* task = nullptr;
  int count = 0;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task = task_;
    count = count_;
  }
  for (;;) {
    int i = next_.load();
    while (i < count && !next_.compare_exchange_weak(i, i + 1)) {
    }
    if (i >= count) return;
    try {
      (*task)(i, slot);
    } catch (...) {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!error_) error_ = std::current_exception();
    }
  }
}

void WorkerPool::workerLoop(int slot) {
  std::uint64_t seen = 0;
  std::unique_lock<std::mutex> lock(mutex_);
  for (;;) {
    if (spin_.count() > 0) {
      lock.unlock();
      spinUntil(spin_, [&] { return stop_.load() || generation_.load() != seen; });
      lock.lock();
    }
    start_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    ++busy_;
    lock.unlock();
    drain(slot);
    lock.lock();
    if (--busy_ == 0) done_.notify_all();
  }
}

void WorkerPool::run(int count, const std::function<void(int)>& task) {
  run(count, std::function<void(int, int)>([&task](int i, int) { task(i); }));
}

void WorkerPool::run(int count, const std::function<void(int, int)>& task) {
  if (count <= 0) return;
  std::lock_guard<std::mutex> serial(run_mutex_);
  if (workers_.empty() || count == 1) {
    std::exception_ptr error;
    for (int i = 0; i < count; ++i) {
      try {
        task(i, 0);
      } catch (...) {
        if (!error) error = std::current_exception();
      }
    }
    if (error) std::rethrow_exception(error);
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    task_ = &task;
    count_ = count;
    next_ = 0;
    error_ = nullptr;
    ++generation_;
  }
  start_.notify_all();
  drain(0);
  std::exception_ptr error;
  {
    // Every index is taken; wait for the workers still inside a task of this job.
    spinUntil(spin_, [&] { return busy_.load() == 0; });
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [&] { return busy_ == 0; });
    task_ = nullptr;
    count_ = next_ = 0;
    error = error_;
    error_ = nullptr;
  }
  if (error) std::rethrow_exception(error);
}

WorkerPool& LazyWorkerPool::get(int threads, std::chrono::microseconds spin) const {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!pool_) pool_ = std::make_unique<WorkerPool>(std::max(1, threads), spin);
  return *pool_;
}

}  // namespace racer::core
