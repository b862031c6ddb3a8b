#include "racer/sim/quadrotor_sim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <memory>

namespace racer::sim {
namespace {

// RK4 at 1 kHz on smooth dynamics over a few seconds: global error ~ h^4 |f^(5)| T ~ 1e-12;
// 1e-8 leaves margin for rounding and quaternion renormalisation.
constexpr double kClosedFormTolerance = 1e-8;
// Stiffer parts: the 20 ms motor lag at h = 1 ms has RK4 local error (h/tau)^5/120 ~ 3e-9 of the
// step size in thrust (10 N) per step; the attitude's 3 rad sweep ~1e-9 rad.
constexpr double kMotorLagTolerance = 1e-6;  // N
constexpr double kAttitudeTolerance = 1e-8;  // rad

core::QuadrotorParams testParams() {
  core::QuadrotorParams p;
  p.mass = 0.85;
  p.gravity = 9.81;
  p.thrust_min = 0.0;
  p.thrust_max = 30.0;
  p.body_rate_max = 12.0;
  p.motor_time_constant = 0.02;
  return p;
}

QuadrotorState hoverState(const core::QuadrotorParams& p, const Eigen::Vector3d& position) {
  QuadrotorState s;
  s.p_world = position;
  s.thrust = p.mass * p.gravity;
  return s;
}

TEST(QuadrotorSim, FreeFallMatchesClosedForm) {
  const core::QuadrotorParams p = testParams();
  QuadrotorState s;
  s.p_world = Eigen::Vector3d(0, 0, 100);
  s.v_world = Eigen::Vector3d(1.0, -2.0, 3.0);
  QuadrotorSim sim(p, {}, s);
  sim.advance({0.0, Eigen::Vector3d::Zero()}, 2.0);
  const double t = sim.time();
  EXPECT_NEAR(t, 2.0, 1e-9);
  const Eigen::Vector3d expected =
      s.p_world + s.v_world * t - 0.5 * p.gravity * t * t * Eigen::Vector3d::UnitZ();
  EXPECT_LT((sim.state().p_world - expected).norm(), kClosedFormTolerance);
  EXPECT_NEAR(sim.state().v_world.z(), 3.0 - p.gravity * t, kClosedFormTolerance);
}

TEST(QuadrotorSim, HoverIsAnEquilibrium) {
  core::QuadrotorParams p = testParams();
  p.drag = {0.3, 0.2, 0.02};
  const Eigen::Vector3d start(1, 2, 3);
  QuadrotorSim sim(p, {}, hoverState(p, start));
  sim.advance({p.mass * p.gravity, Eigen::Vector3d::Zero()}, 5.0);
  EXPECT_LT((sim.state().p_world - start).norm(), kClosedFormTolerance);
  EXPECT_LT(sim.state().v_world.norm(), kClosedFormTolerance);
  EXPECT_TRUE(sim.state().world_q_body.isApprox(Eigen::Quaterniond::Identity(), 1e-12));
  EXPECT_TRUE(sim.collisions().empty());
}

TEST(QuadrotorSim, MotorLagIsFirstOrder) {
  const core::QuadrotorParams p = testParams();
  QuadrotorSim sim(p, {}, hoverState(p, {0, 0, 50}));
  const double f0 = p.mass * p.gravity, f1 = 20.0;
  sim.advance({f1, Eigen::Vector3d::Zero()}, p.motor_time_constant);
  // f(t) = f1 + (f0 - f1) exp(-t / tau) at t = tau.
  EXPECT_NEAR(sim.state().thrust, f1 + (f0 - f1) * std::exp(-1.0), kMotorLagTolerance);
  // Commands above the limit saturate.
  sim.advance({1e3, Eigen::Vector3d::Zero()}, 1.0);
  EXPECT_NEAR(sim.state().thrust, p.thrust_max, 1e-6);
}

TEST(QuadrotorSim, RateLoopStepResponse) {
  const core::QuadrotorParams p = testParams();
  QuadrotorSimOptions options;
  options.rate_gain = 20.0;
  QuadrotorSim sim(p, options, hoverState(p, {0, 0, 50}));
  const double w_cmd = 2.0;
  const double tau = 1.0 / options.rate_gain;
  sim.advance({p.mass * p.gravity, Eigen::Vector3d(w_cmd, 0, 0)}, tau);
  // Unsaturated P loop on a single axis: w(t) = w_cmd (1 - exp(-k t)).
  EXPECT_NEAR(sim.state().omega_body.x(), w_cmd * (1.0 - std::exp(-1.0)), 1e-8);
  sim.advance({p.mass * p.gravity, Eigen::Vector3d(w_cmd, 0, 0)}, 10 * tau);
  EXPECT_NEAR(sim.state().omega_body.x(), w_cmd, 1e-3);
  EXPECT_NEAR(sim.state().omega_body.y(), 0.0, 1e-12);

  // Torque-limited: the initial angular acceleration is tau_max / J.
  QuadrotorSimOptions limited = options;
  limited.torque_max = Eigen::Vector3d(0.002, 0.002, 0.002);  // N m -> 2 rad/s^2 on J = 1e-3
  QuadrotorSim slow(p, limited, hoverState(p, {0, 0, 50}));
  slow.advance({p.mass * p.gravity, Eigen::Vector3d(w_cmd, 0, 0)}, 0.1);
  EXPECT_NEAR(slow.state().omega_body.x(), 0.002 / p.inertia.x() * 0.1, 1e-9);
  // Rate commands saturate at body_rate_max.
  QuadrotorSim fast(p, options, hoverState(p, {0, 0, 50}));
  fast.advance({p.mass * p.gravity, Eigen::Vector3d(0, 0, 100.0)}, 1.0);
  EXPECT_NEAR(fast.state().omega_body.z(), p.body_rate_max, 1e-6);
}

TEST(QuadrotorSim, DragTerminalVelocity) {
  core::QuadrotorParams p = testParams();
  p.drag = {0.4, 0.3, 0.05};
  QuadrotorState s;
  s.p_world = Eigen::Vector3d(0, 0, 1000);
  QuadrotorSim sim(p, {}, s);
  sim.advance({0.0, Eigen::Vector3d::Zero()}, 60.0);
  // Level body, vertical fall: m g = dv (1 + cp v) v (published drag model, force in N).
  const double dv = p.drag.dv, cp = p.drag.cp, weight = p.mass * p.gravity;
  const double v_terminal = (-dv + std::sqrt(dv * dv + 4.0 * dv * cp * weight)) / (2.0 * dv * cp);
  EXPECT_NEAR(sim.state().v_world.z(), -v_terminal, 1e-6);

  // Horizontal linear drag at hover thrust, cp = 0: v_x(t) = v0 exp(-(dh/m) t) (vertical
  // unaffected).
  p.drag = {0.4, 0.3, 0.0};
  const double rate = 0.4 / p.mass;  // 1/s
  QuadrotorState h = hoverState(p, {0, 0, 10});
  h.v_world = Eigen::Vector3d(5.0, 0, 0);
  QuadrotorSim coast(p, {}, h);
  coast.advance({p.mass * p.gravity, Eigen::Vector3d::Zero()}, 2.0);
  EXPECT_NEAR(coast.state().v_world.x(), 5.0 * std::exp(-rate * 2.0), kClosedFormTolerance);
  EXPECT_NEAR(coast.state().p_world.x(), 5.0 / rate * (1.0 - std::exp(-rate * 2.0)),
              kClosedFormTolerance);
  EXPECT_NEAR(coast.state().p_world.z(), 10.0, kClosedFormTolerance);
}

// The published drag force -R diag(dh, dh, dv) R^T (1 + cp |v|) v, by hand for dh = 0.35 kg/s,
// dv = 0.2 kg/s, cp = 0.03 s/m, v = (6, -3, 2) m/s (|v| = 7, w = 1.21 v = (7.26, -3.63, 2.42))
// and body z = (0, 0.6, 0.8) (z . w = -0.242): force = -(0.35 w + (-0.15)(-0.242) z)
// = (-2.541, 1.24872, -0.87604) N; the acceleration is force / m. The MPC model
// (tests/control/model_test.cpp) checks the same force.
TEST(QuadrotorSim, DragForceMatchesHandComputedValue) {
  constexpr double kHandValueTolerance = 1e-12;  // m/s^2, exact decimal inputs
  core::QuadrotorParams p = testParams();
  p.drag = {0.35, 0.2, 0.03};
  QuadrotorState s;
  s.v_world = Eigen::Vector3d(6, -3, 2);
  // Rx(theta) e3 = (0, -sin theta, cos theta) = (0, 0.6, 0.8).
  s.world_q_body = Eigen::AngleAxisd(-std::asin(0.6), Eigen::Vector3d::UnitX());
  const QuadrotorSim sim(p, {}, s);
  const Eigen::Vector3d expected_force(-2.541, 1.24872, -0.87604);
  EXPECT_LT((sim.dragAcceleration(s, Eigen::Vector3d::Zero()) - expected_force / p.mass).norm(),
            kHandValueTolerance);
  // Wind: only the air-relative velocity counts.
  const Eigen::Vector3d wind(1.5, -0.5, 0.25);
  QuadrotorState moving = s;
  moving.v_world += wind;
  EXPECT_LT((sim.dragAcceleration(moving, wind) - expected_force / p.mass).norm(),
            kHandValueTolerance);
  // Zero drag: no force at all.
  const QuadrotorSim no_drag(testParams(), {}, s);
  EXPECT_EQ(no_drag.dragAcceleration(s, Eigen::Vector3d::Zero()).norm(), 0.0);
}

// Constant roll rate w with constant thrust f, no drag: R(t) = Rx(w t), so
//   v_y = (f/m)(cos wt - 1)/w,          v_z = (f/m) sin(wt)/w - g t,
//   p_y = (f/m)(sin(wt)/w - t)/w,       p_z = (f/m)(1 - cos wt)/w^2 - g t^2 / 2.
TEST(QuadrotorSim, Rk4MatchesRotatingThrustClosedForm) {
  core::QuadrotorParams p = testParams();
  const double w = 1.5, f = 12.0;
  QuadrotorState s;
  s.omega_body = Eigen::Vector3d(w, 0, 0);
  s.thrust = f;
  auto run = [&](double step) {
    QuadrotorSimOptions o;
    o.step = step;
    QuadrotorSim sim(p, o, s);
    sim.advance({f, Eigen::Vector3d(w, 0, 0)}, 2.0);
    const double t = sim.time(), fm = f / p.mass;
    const Eigen::Vector3d p_expected(
        0.0, fm * (std::sin(w * t) / w - t) / w,
        fm * (1.0 - std::cos(w * t)) / (w * w) - 0.5 * p.gravity * t * t);
    const Eigen::Vector3d v_expected(0.0, fm * (std::cos(w * t) - 1.0) / w,
                                     fm * std::sin(w * t) / w - p.gravity * t);
    const Eigen::Quaterniond q_expected(Eigen::AngleAxisd(w * t, Eigen::Vector3d::UnitX()));
    EXPECT_LT(sim.state().world_q_body.angularDistance(q_expected), kAttitudeTolerance);
    return (sim.state().p_world - p_expected).norm() + (sim.state().v_world - v_expected).norm();
  };
  const double error_1khz = run(1e-3);
  EXPECT_LT(error_1khz, kClosedFormTolerance);
  // Fourth order: halving the step from 20 ms to 10 ms cuts the error ~16x (>= 10x accepted).
  const double e20 = run(0.02), e10 = run(0.01);
  EXPECT_GT(e20 / e10, 10.0) << e20 << " " << e10;
}

TEST(QuadrotorSim, WindIsSeededAndPushesTheDrone) {
  core::QuadrotorParams p = testParams();
  p.drag = {0.4, 0.3, 0.0};
  QuadrotorSimOptions o;
  o.wind.enabled = true;
  o.wind.mean_world = Eigen::Vector3d(2.0, 0, 0);
  o.wind.gust_std = 1.0;
  o.wind.seed = 3;
  QuadrotorSim a(p, o, hoverState(p, {0, 0, 10})), b(p, o, hoverState(p, {0, 0, 10}));
  const QuadrotorCommand hover{p.mass * p.gravity, Eigen::Vector3d::Zero()};
  a.advance(hover, 3.0);
  b.advance(hover, 3.0);
  EXPECT_EQ(a.state().p_world, b.state().p_world);  // same seed, same run
  EXPECT_GT(a.state().v_world.x(), 0.5);            // dragged downwind (v -> wind, rate dh)
  o.wind.seed = 4;
  QuadrotorSim c(p, o, hoverState(p, {0, 0, 10}));
  c.advance(hover, 3.0);
  EXPECT_NE(a.state().p_world, c.state().p_world);
}

TEST(QuadrotorSim, CollisionsWithGatesObstaclesAndGround) {
  const core::QuadrotorParams p = testParams();
  core::Track track;
  core::Gate ring;
  ring.id = "ring";
  ring.center = Eigen::Vector3d(5, 0, 2);
  ring.radius = 0.8;
  ring.thickness = 0.1;
  ring.motion = std::make_shared<core::StaticMotion>(ring.center);
  track.gates.push_back(ring);
  core::Gate rect;
  rect.id = "rect";
  rect.shape = core::GateShape::kRectangle;
  rect.center = Eigen::Vector3d(10, 0, 2);
  rect.size = Eigen::Vector2d(1.5, 1.0);
  rect.thickness = 0.1;
  rect.yaw_deg = 90.0;  // normal along +y, width along -x
  // Moves up at 1 m/s: at t = 1 the centre is at z = 3.
  rect.motion = std::make_shared<core::LinearMotion>(rect.center, Eigen::Vector3d(0, 0, 1), 0.0);
  track.gates.push_back(rect);
  core::Obstacle ob;
  ob.id = "ob";
  ob.center = Eigen::Vector3d(0, 5, 2);
  ob.semi_axes = Eigen::Vector3d(1.0, 0.5, 0.5);
  ob.motion = std::make_shared<core::StaticMotion>(ob.center);
  track.obstacles.push_back(ob);

  // Geometry helpers.
  EXPECT_NEAR(distanceToGateFrame(ring, 0.0, ring.center), 0.8 - 0.05, 1e-12);
  EXPECT_NEAR(distanceToGateFrame(ring, 0.0, ring.center + Eigen::Vector3d(0, 0.8, 0)), 0.0, 1e-12);
  EXPECT_NEAR(distanceToGateFrame(ring, 0.0, ring.center + Eigen::Vector3d(0.3, 0, 0.8)), 0.25,
              1e-12);
  EXPECT_NEAR(distanceToGateFrame(rect, 1.0, Eigen::Vector3d(10, 0, 3)), 0.5,
              1e-12);  // bottom/top bar
  EXPECT_NEAR(distanceToGateFrame(rect, 1.0, Eigen::Vector3d(10, 0, 3.55)), 0.0, 1e-12);
  EXPECT_NEAR(distanceToGateFrame(rect, 1.0, Eigen::Vector3d(10.8, 0, 3)), 0.0, 1e-12);
  EXPECT_GT(distanceToGateFrame(rect, 0.0, Eigen::Vector3d(10, 0, 3.55)), 0.3);  // not yet there
  EXPECT_NEAR(obstacleEllipsoidValue(ob, 0.0, Eigen::Vector3d(1, 5, 2), 0.0), 1.0, 1e-12);

  auto collisionsAt = [&](const Eigen::Vector3d& position, double t) {
    QuadrotorSimOptions o;
    o.collision_radius = 0.1;
    QuadrotorSim sim(p, o, hoverState(p, position), t);
    sim.setTrack(&track);
    return sim.checkCollisions();
  };
  EXPECT_TRUE(collisionsAt(ring.center, 0.0).empty());  // flying through the opening
  auto c = collisionsAt(ring.center + Eigen::Vector3d(0.0, 0.0, 0.8), 0.0);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, Collision::Kind::kGate);
  EXPECT_EQ(c[0].index, 0);
  c = collisionsAt(Eigen::Vector3d(10.0, 0.0, 3.5), 1.0);  // the moving rectangle's top bar
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].index, 1);
  EXPECT_TRUE(collisionsAt(Eigen::Vector3d(10.0, 0.0, 3.5), 0.0).empty());
  c = collisionsAt(Eigen::Vector3d(0.5, 5.0, 2.2), 0.0);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, Collision::Kind::kObstacle);
  c = collisionsAt(Eigen::Vector3d(0.0, 0.0, -0.01), 0.0);
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].kind, Collision::Kind::kGround);

  // A falling drone records one ground contact episode, at the time it crosses z = 0.
  QuadrotorState fall;
  fall.p_world = Eigen::Vector3d(20, 0, 1.0);
  QuadrotorSim sim(p, {}, fall);
  sim.setTrack(&track);
  sim.advance({0.0, Eigen::Vector3d::Zero()}, 1.0);
  ASSERT_EQ(sim.collisions().size(), 1u);
  EXPECT_EQ(sim.collisions()[0].kind, Collision::Kind::kGround);
  EXPECT_NEAR(sim.collisions()[0].t, std::sqrt(2.0 / p.gravity), 2e-3);
}

TEST(QuadrotorSimOptions, RejectsInvalid) {
  QuadrotorSimOptions o;
  std::string why;
  EXPECT_TRUE(o.isValid(&why));
  o.step = 0.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_NE(why.find("step"), std::string::npos);
  o = QuadrotorSimOptions();
  o.torque_max.x() = -1.0;
  EXPECT_FALSE(o.isValid(&why));
  EXPECT_THROW(QuadrotorSim(testParams(), o), std::invalid_argument);
}

}  // namespace
}  // namespace racer::sim
