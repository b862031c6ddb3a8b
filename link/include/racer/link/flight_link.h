#pragma once
// `racer fly`: the runtime pipeline (runtime::Pipeline, runtime::Controller, a plan executor)
// flying a MAVLink vehicle. What differs from the other modes is only the odometry source (the
// autopilot's ODOMETRY, or LOCAL_POSITION_NED + ATTITUDE_QUATERNION, through OffboardClient),
// the command sink (SET_ATTITUDE_TARGET body rates + normalised thrust) and the clock (wall).
//
//   control thread (tick at control_rate)   link in, failsafes, detections -> tracks,
//                                           Pipeline::update, Controller -> SET_ATTITUDE_TARGET
//   frame thread (runFlight)                newest depth frame -> Pipeline::perceive at the
//                                           odometry interpolated to its capture time
//   planner thread                          the executor's (runtime::threadedExecutor)
//
// Phases: connecting (autopilot HEARTBEAT and odometry; the global reference is planned here,
// before any setpoint) -> starting (hover setpoints stream while the first local replan, from the
// start state at race time 0, is solved; with `arm`, arm and PX4 OFFBOARD are
// requested after offboard_after s of streaming; without it the pilot does both) -> racing
// (race time 0 = the arrival of the vehicle's offboard acceptance) -> finished / failsafe /
// timeout. Failsafes while starting or racing: no autopilot HEARTBEAT for link.heartbeat_timeout
// (kHeartbeatTimeout, 0.95 s: fired within 1 s of the last heartbeat) or odometry older than
// 100 ms -> one level-attitude hover setpoint at hover thrust and (when we armed) MAV_CMD_NAV_LAND,
// then the session ends with a one-line reason. An odometry jump beyond the bound -> the MPC
// holds the new estimate's position and the next replan starts from the estimate (the plan in
// flight is > replan_from_state_distance away), then racing continues.
// Without a map the session holds the start position (a link and controller check).

#include <Eigen/Geometry>
#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "racer/core/camera.h"
#include "racer/core/quadrotor.h"
#include "racer/core/track.h"
#include "racer/datasets/live.h"
#include "racer/link/offboard_client.h"
#include "racer/runtime/controller.h"
#include "racer/runtime/pipeline.h"
#include "racer/runtime/sources.h"

namespace racer::link {

/// The wall clock of a flight: std::chrono::steady_clock in seconds (the clock of
/// datasets::LiveFrame::captured).
class SteadyClock final : public runtime::Clock {
 public:
  double now() const override;
};
double steadySeconds(datasets::LiveClock::time_point time);

/// The autopilot's odometry (latest sample) as the pipeline's estimate, propagated from its
/// arrival to t at constant velocity and body rate; nullopt when none arrived or it is older
/// than max_age at t (s, the client's clock).
class MavlinkOdometry final : public runtime::OdometrySource {
 public:
  MavlinkOdometry(const OffboardClient& client, double max_age)
      : client_(client), max_age_(max_age) {}
  std::optional<core::QuadrotorState> estimate(double t) override;

 private:
  const OffboardClient& client_;
  double max_age_;
};

/// Controller commands as SET_ATTITUDE_TARGET (FLU rates -> FRD, thrust -> ThrustMap throttle).
class MavlinkCommandSink final : public runtime::CommandSink {
 public:
  explicit MavlinkCommandSink(OffboardClient& client) : client_(client) {}
  void send(double t, const core::ThrustRateCommand& command) override;
  int sent() const { return sent_; }
  int failed() const { return failed_; }
  /// s: times (client clock) of the setpoints that left.
  const std::vector<double>& sendTimes() const { return send_times_; }

 private:
  OffboardClient& client_;
  int sent_ = 0, failed_ = 0;
  std::vector<double> send_times_;
};

struct FlightOptions {
  double control_rate = 100.0;  ///< Hz, controller commands = SET_ATTITUDE_TARGET, >= 50
  bool arm = false;             ///< request arming and PX4 OFFBOARD ourselves
  double offboard_after = 0.5;  ///< s of streamed setpoints before arm / offboard requests
  double command_retry = 0.5;   ///< s between repeated arm / offboard requests
  double start_timeout = 5.0;   ///< s for the autopilot + odometry, then for armed offboard
  double timeout = 60.0;        ///< s of race time (without a map: how long to hold)
  double finish_radius = 1.0;   ///< m: racing ends this close to the map's finish (estimate)
  /// Racing ends by itself at the map's finish (or past the last gate without one) on the
  /// estimate. false: only the caller ends it (`racer sitl`, where the vehicle judges the finish
  /// on the truth as `racer simulate` does, so drift cannot end the lap short of it).
  bool end_at_finish = true;
  double history = 1.0;        ///< s of odometry kept for the poses of frames
  double max_pose_gap = 0.05;  ///< s: a frame farther from every odometry sample is skipped
  bool land_at_end = true;     ///< MAV_CMD_NAV_LAND at the end and on failsafes, when we armed
  /// ids, failsafe thresholds (odometry 100 ms, heartbeat 0.95 s, jump 1 m), hover
  OffboardClientOptions link;
  runtime::ControllerOptions controller;
  runtime::PipelineOptions pipeline;
  bool isValid(std::string* why) const;
};

enum class FlightPhase { kConnecting, kStarting, kRacing, kFinished, kFailsafe, kTimeout };
const char* toString(FlightPhase phase);

/// One control tick while racing (race time, the estimate the controller used).
struct FlightLogRow {
  double t = 0.0;  ///< s of race time
  core::QuadrotorState estimate;
  Eigen::Vector3d p_ref_world = Eigen::Vector3d::Zero();
  core::ThrustRateCommand command;
  int next_gate = 0;
  Eigen::Vector3d next_gate_estimate = Eigen::Vector3d::Zero();
  double odometry_age = 0.0;  ///< s
};

struct FlightPlanRecord {
  double t = 0.0;  ///< s of race time when it took over
  std::vector<Eigen::Vector3d> points;
};

struct FlightResult {
  FlightPhase phase = FlightPhase::kConnecting;
  std::string reason;  ///< one line: why the session ended
  bool ok() const { return phase == FlightPhase::kFinished; }
  double race_start = 0.0;  ///< s (clock) when racing began; 0 if it never did
  double race_time = 0.0;   ///< s raced
  std::vector<FlightLogRow> log;
  std::vector<FlightPlanRecord> plans;
  std::vector<runtime::MeasurementBatch> batches;  ///< integrated (gate detections kept only)
  std::vector<double> setpoint_times;              ///< s (clock), every SET_ATTITUDE_TARGET
  std::vector<double> odometry_age_ms;             ///< per racing tick
  std::vector<double> mpc_ms;
  int frames_perceived = 0, frames_without_pose = 0, frames_before_start = 0;
  int odometry_jumps = 0;
  bool failsafe_hover_sent = false, land_sent = false;
  runtime::PipelineStats pipeline;
  std::vector<Eigen::Vector3d> final_gate_estimates;  ///< per map gate at the race end
  OffboardClientStats link;
};

class FlightSession {
 public:
  /// map: the prior map the planner is given (nullopt: hold the start position). Throws
  /// std::invalid_argument for invalid options, parameters, camera or map.
  FlightSession(Transport& transport, const core::QuadrotorParams& quadrotor,
                const core::PinholeCamera& camera, std::optional<core::Track> map,
                FlightOptions options, const runtime::ExecutorFactory& make_executor);
  ~FlightSession();

  /// Control thread: reads the link (waiting at most wait_ms for the first bytes) and sends our
  /// HEARTBEAT when due.
  void poll(double now, int wait_ms = 0);
  /// Control thread: one control step at `now` (s, clock). Returns the phase after it.
  FlightPhase tick(double now);
  /// Frame thread (safe beside tick): a depth frame; frame.t is its capture time on the clock.
  void perceive(const core::DepthImageView& frame);

  /// Ends the session now (device failure, operator stop): the failsafe hover and land while
  /// starting or racing.
  void abort(double now, const std::string& reason);
  /// Ends a race that someone else judged complete (the simulated vehicle's scoring on the
  /// truth): finished, then land when we armed. Control thread; before racing it aborts.
  void finish(double now, const std::string& reason);

  FlightPhase phase() const { return phase_.load(); }
  const FlightOptions& options() const { return options_; }
  bool ended() const;
  /// The outcome (complete once ended()).
  FlightResult result() const;
  const OffboardClient& client() const { return client_; }
  /// Progress lines (phase changes, failsafes, passages with verbose).
  void setLog(std::function<void(const std::string&)> log, bool verbose);

 private:
  void connect(double now);
  void start(double now);
  void race(double now);
  void end(double now, FlightPhase phase, const std::string& reason);
  void failsafe(double now, const std::string& reason);
  void recordOdometry();
  std::optional<Eigen::Isometry3d> poseAt(double t_clock) const;
  void say(const std::string& line) const;

  core::QuadrotorParams quadrotor_;
  FlightOptions options_;
  OffboardClient client_;
  MavlinkOdometry odometry_;
  MavlinkCommandSink sink_;
  runtime::Controller controller_;
  std::optional<core::Track> map_;
  std::unique_ptr<runtime::Pipeline> pipeline_;           // with a map
  std::unique_ptr<runtime::PerceptionStage> perception_;  // without one (detection only)
  std::atomic<FlightPhase> phase_{FlightPhase::kConnecting};
  std::atomic<double> race_start_{0.0};
  std::atomic<bool> racing_{false};
  std::optional<double> t_begin_, t_stream_start_, t_arm_request_, t_mode_request_;
  Eigen::Vector3d start_p_ = Eigen::Vector3d::Zero();
  double last_tick_ = 0.0;

  std::mutex perceive_mutex_;  // one perceive at a time; end() waits for the one in progress
  mutable std::mutex mutex_;   // guards history_, pending_, the frame counters
  std::deque<std::pair<double, Eigen::Isometry3d>> history_;     // clock s, pose
  std::deque<std::pair<double, Eigen::Isometry3d>> unrecorded_;  // control thread: not yet in it
  std::deque<runtime::MeasurementBatch> pending_;                // perceived, not integrated
  double last_history_t_ = -1.0;
  FlightResult result_;
  std::function<void(const std::string&)> log_;
  bool verbose_ = false;
};

/// nice value added to the flight's compute threads (planner, perception): below the control
/// loop, which must keep its 100 Hz and its odometry fresh on a busy companion computer (the
/// failsafes fire after 100 ms without odometry). Raising nice needs no privilege.
constexpr int kComputeNice = 5;
/// Lowers the calling thread's priority by `nice` (Linux: per thread, inherited by the threads
/// it creates). False when the system refused.
bool lowerThreadPriority(int nice);
/// The flight's planner: runtime::threadedExecutor() with its worker (and the replanner's
/// candidate threads it spawns) at kComputeNice.
runtime::ExecutorFactory flightExecutor();

/// The wall-clock flight: the control loop at control_rate on the calling thread, frames from
/// `device` (may be null: no camera) through datasets::runLiveLoop on a frame thread at
/// kComputeNice (the newest
/// frame wins; replaced frames are counted as dropped), until the session ends or `stop`.
/// Frame capture times: the image stamp when device_stamps_steady (seconds of SteadyClock, the
/// in-process simulator), otherwise the arrival time minus frame_latency s.
struct FlightRunOptions {
  bool device_stamps_steady = false;
  double frame_latency = 0.0;  ///< s, capture -> arrival of a device's frame
  double grab_timeout = 2.0;   ///< s without a frame = device failure
};
struct FlightRun {
  FlightResult result;
  datasets::LiveStats frames;        ///< captured, processed, dropped, latencies
  std::vector<double> tick_late_ms;  ///< per racing tick: ms after it was due (scheduling)
};
/// stop(now): polled every tick (now in SteadyClock s); true aborts the session ("stopped").
using FlightStop = std::function<bool(double now)>;
FlightRun runFlight(FlightSession& session, datasets::LiveDevice* device,
                    const FlightRunOptions& options = {}, const FlightStop& stop = {});

}  // namespace racer::link
