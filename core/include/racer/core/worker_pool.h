#pragma once
// A fixed set of worker threads for data-parallel loops (renderer rows, planner candidates),
// started once instead of per call. Starting threads per frame and per replan maps and unmaps a
// stack each time; on a loaded machine a preempted thread holding the address-space lock then
// stalls every thread of the process that faults a page (the control loop of `racer sitl`
// included). Threads inherit the nice value of the thread that first uses the pool.

#include <atomic>
#include <chrono>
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
  /// `threads` >= 1 threads in all: the caller of run() plus threads - 1 workers. With `spin`
  /// > 0 an idle worker polls for the next job that long before it sleeps, and run() polls
  /// that long for the workers to finish: jobs of tens of microseconds each, one after another
  /// (the planner's cost evaluations), then do not wait for a thread to be woken.
  explicit WorkerPool(int threads,
                      std::chrono::microseconds spin = std::chrono::microseconds::zero());
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int threads() const { return static_cast<int>(workers_.size()) + 1; }
  /// Calls task(i) once for every i in [0, count), spread over the workers and the calling
  /// thread; returns when all calls returned. The first exception a task throws is rethrown
  /// here (the other indices still run). Concurrent calls are served one after another.
  void run(int count, const std::function<void(int)>& task);
  /// Same, calling task(i, slot) where slot in [0, threads()) names the thread making the call
  /// (0 = the caller of run()): no two calls with one slot run at once, so per-slot scratch
  /// needs no lock.
  void run(int count, const std::function<void(int index, int slot)>& task);

 private:
  void workerLoop(int slot);
  void drain(int slot);  // takes indices of the current job until none is left

  std::vector<std::thread> workers_;
  std::mutex run_mutex_;  // one job at a time
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(int, int)>* task_ = nullptr;
  int count_ = 0;
  std::atomic<int> next_{0};  // next index to take (compare-exchange, never past count_)
  // Changed under mutex_; atomic so that the spin phases can read them without it.
  std::atomic<int> busy_{0};
  std::atomic<std::uint64_t> generation_{0};
  std::atomic<bool> stop_{false};
  std::chrono::microseconds spin_;
  std::exception_ptr error_;
};

/// A pool created on first use with a thread count known only then, for classes that are
/// copied (a copy gets its own, not yet created pool) and used from const methods.
class LazyWorkerPool {
 public:
  LazyWorkerPool() = default;
  LazyWorkerPool(const LazyWorkerPool&) {}
  LazyWorkerPool& operator=(const LazyWorkerPool&) { return *this; }
  /// The pool, created with `threads` threads and `spin` (WorkerPool) by the first call
  /// (later arguments are ignored).
  WorkerPool& get(int threads,
                  std::chrono::microseconds spin = std::chrono::microseconds::zero()) const;

 private:
  mutable std::mutex mutex_;
  mutable std::unique_ptr<WorkerPool> pool_;
};

}  // namespace racer::core
