#include "racer/runtime/plan_executor.h"

#include <cmath>
#include <stdexcept>

#include "racer/core/status.h"

#ifdef __linux__
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

namespace racer::runtime {

ExecutorFactory simulatedExecutor(double latency, bool measured_latency) {
  return [=](const core::QuadrotorParams& quadrotor, const planning::ReplannerOptions& options) {
    return std::unique_ptr<PlanExecutor>(
        new SimulatedPlanExecutor(quadrotor, options, latency, measured_latency));
  };
}

bool ThreadedExecutorOptions::isValid(std::string* why) const {
  const auto bad = [&](const char* message) {
    if (why) *why = message;
    return false;
  };
  if (repetitions < 1 || repetitions > 1000) return bad("repetitions: must be in 1..1000");
  if (!(min_solve_ms >= 0.0 && min_solve_ms <= 10000.0))
    return bad("min_solve_ms: must be in 0..10000");
  if (planner_nice < 0 || planner_nice > 19) return bad("planner_nice: must be in 0..19");
  return true;
}

ExecutorFactory threadedExecutor(ThreadedExecutorOptions threading) {
  return [=](const core::QuadrotorParams& quadrotor, const planning::ReplannerOptions& options) {
    return std::unique_ptr<PlanExecutor>(new ThreadedPlanExecutor(quadrotor, options, threading));
  };
}

double solveCandidate(planning::Replanner& replanner, PlanCandidate* c, int repetitions,
                      double min_ms) {
  const core::Stopwatch watch;
  int solves = 0;
  do {
    c->outcome = replanner.replan(c->input);
    ++solves;
  } while (solves < repetitions || watch.ms() < min_ms);
  const double ms = watch.ms();
  const planning::RacingResult* flyable = c->outcome.flyable();
  c->trajectory =
      flyable ? std::make_shared<core::PiecewisePolynomial>(flyable->trajectory) : nullptr;
  return solves == 1 && c->outcome.compute_ms > 0.0 ? c->outcome.compute_ms : ms;
}

SimulatedPlanExecutor::SimulatedPlanExecutor(const core::QuadrotorParams& quadrotor,
                                             const planning::ReplannerOptions& options,
                                             double latency, bool measured_latency)
    : replanner_(quadrotor, options), latency_(latency), measured_latency_(measured_latency) {
  if (!(latency >= 0.0 && std::isfinite(latency)))
    throw std::invalid_argument("planning latency: must be >= 0");
}

void SimulatedPlanExecutor::setReference(const core::PiecewisePolynomial& reference,
                                         const std::vector<double>& gate_times) {
  replanner_.setReference(reference, gate_times);
}

void SimulatedPlanExecutor::submit(PlanCandidate candidate, double now) {
  SolvedCandidate s;
  s.candidate = std::move(candidate);
  s.compute_ms = solveCandidate(replanner_, &s.candidate);
  s.available = now + (measured_latency_ ? s.compute_ms / 1000.0 : latency_);
  pending_ = std::move(s);
}

std::optional<SolvedCandidate> SimulatedPlanExecutor::poll(double now) {
  if (!pending_ || pending_->available > now + 1e-12) return std::nullopt;
  std::optional<SolvedCandidate> out = std::move(pending_);
  pending_.reset();
  return out;
}

ThreadedPlanExecutor::ThreadedPlanExecutor(const core::QuadrotorParams& quadrotor,
                                           const planning::ReplannerOptions& options,
                                           ThreadedExecutorOptions threading)
    : replanner_(quadrotor, options), threading_(threading) {
  std::string why;
  if (!threading.isValid(&why)) throw std::invalid_argument("planner thread " + why);
  worker_ = std::thread([this] { work(); });
}

ThreadedPlanExecutor::~ThreadedPlanExecutor() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  worker_.join();
}

void ThreadedPlanExecutor::setReference(const core::PiecewisePolynomial& reference,
                                        const std::vector<double>& gate_times) {
  std::unique_lock<std::mutex> lock(mutex_);
  wake_.wait(lock, [this] { return !busy_ && !job_; });  // never while the worker solves
  replanner_.setReference(reference, gate_times);
}

bool ThreadedPlanExecutor::idle() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return !busy_ && !job_ && !done_;
}

void ThreadedPlanExecutor::submit(PlanCandidate candidate, double) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    job_ = std::move(candidate);
  }
  wake_.notify_all();
}

std::optional<SolvedCandidate> ThreadedPlanExecutor::poll(double now) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (!done_) return std::nullopt;
  std::optional<SolvedCandidate> out = std::move(done_);
  done_.reset();
  out->available = now;
  return out;
}

void ThreadedPlanExecutor::work() {
#ifdef __linux__
  // Per-thread nice on Linux (setpriority on the thread id); raising it needs no privilege.
  // A failure leaves the priority as it was, which is only slower under contention.
  if (threading_.planner_nice > 0)
    (void)setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)),
                      getpriority(PRIO_PROCESS, 0) + threading_.planner_nice);
#endif
  for (;;) {
    PlanCandidate candidate;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      wake_.wait(lock, [this] { return stop_ || job_.has_value(); });
      if (stop_) return;
      candidate = std::move(*job_);
      job_.reset();
      busy_ = true;
    }
    SolvedCandidate s;
    s.candidate = std::move(candidate);
    s.compute_ms =
        solveCandidate(replanner_, &s.candidate, threading_.repetitions, threading_.min_solve_ms);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      done_ = std::move(s);
      busy_ = false;
    }
    wake_.notify_all();
  }
}

}  // namespace racer::runtime
