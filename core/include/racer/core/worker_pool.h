#pragma once
// A fixed set of worker threads for data-parallel loops (renderer rows, planner candidates),
// started once instead of per call. Starting threads per frame and per replan maps and unmaps a
// stack each time; on a loaded machine a preempted thread holding the address-space lock then
// stalls every thread of the process that faults a page (the control loop of `racer sitl`
// included). Threads inherit the nice value of the thread that first uses the pool.

#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace racer::core {

class WorkerPool {
 public:
  /// `threads` >= 1 threads in all: the caller of run() plus threads - 1 workers.
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  /// Calls task(i) once for every i in [0, count), spread over the workers and the calling
  /// thread; returns when all calls returned. The first exception a task throws is rethrown
  /// here (the other indices still run). Concurrent calls are served one after another.
  void run(int count, const std::function<void(int)>& task);

 private:
  void workerLoop();
  void drain();  // takes indices of the current job until none is left

  std::vector<std::thread> workers_;
  std::mutex run_mutex_;  // one job at a time
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(int)>* task_ = nullptr;
  int count_ = 0, next_ = 0, busy_ = 0;
  std::uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

/// A pool created on first use with a thread count known only then, for classes that are
/// copied (a copy gets its own, not yet created pool) and used from const methods.
class LazyWorkerPool {
 public:
  LazyWorkerPool() = default;
  LazyWorkerPool(const LazyWorkerPool&) {}
  LazyWorkerPool& operator=(const LazyWorkerPool&) { return *this; }
  /// The pool, created with `threads` threads by the first call (later counts are ignored).
  WorkerPool& get(int threads) const;

 private:
  mutable std::mutex mutex_;
  mutable std::unique_ptr<WorkerPool> pool_;
};

}  // namespace racer::core
