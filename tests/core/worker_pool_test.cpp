#include "racer/core/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <set>
#include <stdexcept>
#include <thread>
#include <vector>

namespace racer::core {
namespace {

TEST(WorkerPool, RunsEveryIndexExactlyOnce) {
  WorkerPool pool(3);
  EXPECT_EQ(pool.threads(), 3);
  for (int count : {0, 1, 2, 7, 1000}) {
    std::vector<std::atomic<int>> calls(count);
    pool.run(count, [&](int i) { calls[i].fetch_add(1); });
    for (int i = 0; i < count; ++i) EXPECT_EQ(calls[i].load(), 1) << count << " " << i;
  }
}

// Threads that ever ran a task of StartsItsThreadsOnceForManyJobs: each thread counts itself
// once, through a thread_local initialised on its first task (thread ids are reused after a
// join, thread_locals are not carried over to a new thread).
std::atomic<int> g_task_threads{0};
void countThisThread() {
  thread_local const bool counted = (g_task_threads.fetch_add(1), true);
  (void)counted;
}

TEST(WorkerPool, StartsItsThreadsOnceForManyJobs) {
  // The point of the pool: 500 jobs (a lap of frames) on the same two workers. Threads started
  // per job would count up to 2 new threads per job.
  WorkerPool pool(3);
  g_task_threads = 0;
  for (int job = 0; job < 500; ++job) pool.run(6, [](int) { countThisThread(); });
  EXPECT_LE(g_task_threads.load(), 3);  // the caller and the two workers
  EXPECT_GE(g_task_threads.load(), 1);
}

TEST(WorkerPool, SingleThreadRunsOnTheCaller) {
  WorkerPool pool(1);
  const std::thread::id caller = std::this_thread::get_id();
  int sum = 0;
  pool.run(10, [&](int i) {
    EXPECT_EQ(std::this_thread::get_id(), caller);
    sum += i;
  });
  EXPECT_EQ(sum, 45);
  int calls = 0;
  EXPECT_THROW(pool.run(4,
                        [&](int i) {
                          ++calls;
                          if (i == 1) throw std::runtime_error("task 1");
                        }),
               std::runtime_error);
  EXPECT_EQ(calls, 4);  // as with workers: the other indices still run
  EXPECT_THROW(WorkerPool(0), std::invalid_argument);
}

TEST(WorkerPool, RethrowsTheFirstExceptionAfterAllIndicesRan) {
  WorkerPool pool(2);
  std::atomic<int> calls{0};
  EXPECT_THROW(pool.run(20,
                        [&](int i) {
                          calls.fetch_add(1);
                          if (i == 3) throw std::runtime_error("task 3");
                        }),
               std::runtime_error);
  EXPECT_EQ(calls.load(), 20);
  // The pool is still usable after a failed job.
  std::atomic<int> again{0};
  pool.run(5, [&](int) { again.fetch_add(1); });
  EXPECT_EQ(again.load(), 5);
}

TEST(WorkerPool, ConcurrentCallersAreServedOneAfterAnother) {
  WorkerPool pool(2);
  std::atomic<int> inside{0}, most{0}, total{0};
  auto job = [&] {
    for (int k = 0; k < 50; ++k)
      pool.run(4, [&](int) {
        total.fetch_add(1);
        const int now = inside.fetch_add(1) + 1;
        int seen = most.load();
        while (now > seen && !most.compare_exchange_weak(seen, now)) {
        }
        inside.fetch_sub(1);
      });
  };
  std::thread a(job), b(job);
  a.join();
  b.join();
  EXPECT_EQ(total.load(), 2 * 50 * 4);
  EXPECT_LE(most.load(), pool.threads());  // never more tasks at once than the pool's threads
}

TEST(WorkerPool, SlotsNameTheCallingThreadAndAreNeverSharedAtOnce) {
  // Per-slot scratch relies on this: a slot is one thread, so no two running calls share one.
  // With and without the spin phase, over many short jobs (as the planner's evaluations).
  for (const std::chrono::microseconds spin :
       {std::chrono::microseconds(0), std::chrono::microseconds(200)}) {
    WorkerPool pool(3, spin);
    std::vector<std::atomic<int>> in_slot(pool.threads());
    std::atomic<int> overlaps{0}, bad_slots{0}, calls{0};
    for (int job = 0; job < 300; ++job)
      pool.run(20, [&](int, int slot) {
        if (slot < 0 || slot >= pool.threads()) {
          ++bad_slots;
          return;
        }
        if (in_slot[slot].fetch_add(1) != 0) ++overlaps;
        ++calls;
        in_slot[slot].fetch_sub(1);
      });
    EXPECT_EQ(bad_slots.load(), 0);
    EXPECT_EQ(overlaps.load(), 0);
    EXPECT_EQ(calls.load(), 300 * 20);
  }
}

TEST(WorkerPool, SlotZeroIsTheCaller) {
  WorkerPool pool(2, std::chrono::microseconds(100));
  const std::thread::id caller = std::this_thread::get_id();
  std::atomic<int> wrong{0};
  for (int job = 0; job < 100; ++job)
    pool.run(8, [&](int, int slot) {
      if ((slot == 0) != (std::this_thread::get_id() == caller)) ++wrong;
    });
  EXPECT_EQ(wrong.load(), 0);
}

TEST(LazyWorkerPool, CreatedOnFirstUseAndNotSharedByCopies) {
  LazyWorkerPool a;
  WorkerPool& pa = a.get(2);
  EXPECT_EQ(&a.get(5), &pa);  // later counts are ignored
  EXPECT_EQ(pa.threads(), 2);
  LazyWorkerPool b = a;
  EXPECT_NE(&b.get(2), &pa);
}

}  // namespace
}  // namespace racer::core
