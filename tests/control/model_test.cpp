// Finite-difference checks of the MPC model's analytic Jacobians and of the flat reference.
#include <gtest/gtest.h>

#include <random>

#include "racer/control/flat_reference.h"
#include "racer/control/quadrotor_model.h"
#include "racer/core/random.h"

namespace racer::control {
namespace {

// Central differences with h = 1e-6 on O(1..10) quantities: truncation ~h^2 |f'''| ~ 1e-11,
// rounding ~1e-16 * 10 / h ~ 1e-9; 1e-6 leaves margin.
constexpr double kFdStep = 1e-6;
constexpr double kFdTolerance = 1e-6;

core::QuadrotorParams dragParams() {
  core::QuadrotorParams p;
  p.mass = 0.85;
  p.thrust_max = 30.0;
  p.body_rate_max = 12.0;
  p.drag = {0.35, 0.15, 0.02};
  return p;
}

TEST(QuadrotorModel, JacobiansMatchFiniteDifferences) {
  const QuadrotorModel model(dragParams());
  std::mt19937 rng(17);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int trial = 0; trial < 30; ++trial) {
    ModelState x;
    x.p_world = core::drawVector3(u, rng) * 5.0;
    x.v_world = core::drawVector3(u, rng) * 6.0;
    x.world_q_body = expQuaternion(core::drawVector3(u, rng) * 1.2);
    ModelInput in{10.0 + 8.0 * u(rng), core::drawVector3(u, rng) * 5.0};
    if (trial == 0) in.body_rate.setZero();  // the small-angle branch
    const double dt = 0.05;
    StateJacobian A;
    InputJacobian B;
    const ModelState next = model.step(x, in, dt, &A, &B);
    for (int j = 0; j < 9; ++j) {
      TangentVector d = TangentVector::Zero();
      d(j) = kFdStep;
      const TangentVector col = (stateDifference(model.step(stateRetract(x, d), in, dt), next) -
                                 stateDifference(model.step(stateRetract(x, -d), in, dt), next)) /
                                (2.0 * kFdStep);
      EXPECT_LT((col - A.col(j)).norm(), kFdTolerance) << "trial " << trial << " A col " << j;
    }
    for (int j = 0; j < 4; ++j) {
      Eigen::Vector4d d = Eigen::Vector4d::Zero();
      d(j) = kFdStep;
      const Eigen::Vector4d uv = in.vector();
      const TangentVector col =
          (stateDifference(model.step(x, ModelInput::fromVector(uv + d), dt), next) -
           stateDifference(model.step(x, ModelInput::fromVector(uv - d), dt), next)) /
          (2.0 * kFdStep);
      EXPECT_LT((col - B.col(j)).norm(), kFdTolerance) << "trial " << trial << " B col " << j;
    }
  }
}

// The published drag force -(dh I + (dv - dh) z z^T) (1 + cp |v|) v by hand (the simulator's
// test checks the same force): dh = 0.35 kg/s, dv = 0.2 kg/s, cp = 0.03 s/m, v = (6, -3, 2)
// (|v| = 7, w = 1.21 v), z = (0, 0.6, 0.8) (z . w = -0.242): force (-2.541, 1.24872, -0.87604) N.
TEST(QuadrotorModel, AccelerationMatchesHandComputedDragForce) {
  constexpr double kHandValueTolerance = 1e-12;  // m/s^2, exact decimal inputs
  core::QuadrotorParams p;
  p.mass = 0.85;
  p.drag = {0.35, 0.2, 0.03};
  const QuadrotorModel model(p, /*speed_epsilon=*/0.0);
  const Eigen::Vector3d v(6, -3, 2), z(0, 0.6, 0.8);
  const Eigen::Vector3d force(-2.541, 1.24872, -0.87604);
  const double thrust = 12.0;
  const Eigen::Vector3d expected =
      thrust / p.mass * z - p.gravity * Eigen::Vector3d::UnitZ() + force / p.mass;
  EXPECT_LT((model.acceleration(v, z, thrust) - expected).norm(), kHandValueTolerance);
  // Without drag the model is f/m z - g e3 exactly.
  core::QuadrotorParams plain = p;
  plain.drag = core::DragParams();
  EXPECT_EQ(QuadrotorModel(plain).acceleration(v, z, thrust),
            (thrust / p.mass * z - p.gravity * Eigen::Vector3d::UnitZ()).eval());
}

// The flat reference's thrust and tilt by hand (the planner's flatness test uses the same
// numbers): m = 0.9 kg, dh = 0.35, dv = 0.2 kg/s, cp = 0.03 s/m, eps = 1e-4 m^2/s^2, level
// cruise v = 8 e1: |v|_e = 8.00000625, z_u = (3.857778361, 0, 9.81),
// f = z . (m g e3 + dv w) = 8.942589155833 N, z = (0.365968732883, 0, 0.930627146903).
TEST(FlatReference, PublishedDragMapHandComputedValues) {
  constexpr double kHandValueTolerance = 1e-9;  // values written to 12 digits
  core::QuadrotorParams p;
  p.mass = 0.9;
  p.drag = {0.35, 0.2, 0.03};
  const FlatReference flat(p, 1e-4);
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  const ReferenceSample r = flat.evaluate(zero, Eigen::Vector3d(8, 0, 0), zero, zero);
  EXPECT_NEAR(r.input.thrust, 8.942589155833, kHandValueTolerance);
  const Eigen::Vector3d z = r.state.world_q_body * Eigen::Vector3d::UnitZ();
  EXPECT_NEAR(z.x(), 0.365968732883, kHandValueTolerance);
  EXPECT_NEAR(z.y(), 0.0, kHandValueTolerance);
  EXPECT_NEAR(z.z(), 0.930627146903, kHandValueTolerance);
  EXPECT_NEAR(r.input.body_rate.norm(), 0.0, kHandValueTolerance);  // steady: no rates
}

TEST(Lie, ExpLogAndRightJacobian) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector3d phi = core::drawVector3(u, rng) * 1.5;
    EXPECT_LT((logQuaternion(expQuaternion(phi)) - phi).norm(), 1e-12);
    const Eigen::Matrix3d Jr = rightJacobian(phi);
    for (int j = 0; j < 3; ++j) {
      Eigen::Vector3d d = Eigen::Vector3d::Zero();
      d(j) = kFdStep;
      const Eigen::Quaterniond base = expQuaternion(phi);
      const Eigen::Vector3d col = (logQuaternion(base.conjugate() * expQuaternion(phi + d)) -
                                   logQuaternion(base.conjugate() * expQuaternion(phi - d))) /
                                  (2.0 * kFdStep);
      EXPECT_LT((col - Jr.col(j)).norm(), kFdTolerance);
    }
  }
}

TEST(Lie, InverseRightJacobian) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 20; ++i) {
    const Eigen::Vector3d phi = core::drawVector3(u, rng) * (i == 0 ? 1e-7 : 1.5);
    EXPECT_LT((inverseRightJacobian(phi) * rightJacobian(phi) - Eigen::Matrix3d::Identity()).norm(),
              1e-12);
  }
}

// The flat reference must be consistent with the model: thrust and attitude reproduce the
// acceleration, and the body rates equal R^T R' (finite differences along the trajectory).
TEST(FlatReference, ConsistentWithModelAndRates) {
  constexpr double kAccelerationTolerance = 1e-9;  // m/s^2
  constexpr double kRateTolerance = 1e-5;          // rad/s (FD with h = 1e-5 s)
  const core::QuadrotorParams params = dragParams();
  const FlatReference flat(params);
  const QuadrotorModel model(params);
  // A smooth 3-D curve with analytic derivatives.
  auto p = [](double t) {
    return Eigen::Vector3d(4 * std::sin(t), 3 * std::sin(2 * t), 2 + 0.5 * std::cos(1.5 * t));
  };
  auto d1 = [](double t) {
    return Eigen::Vector3d(4 * std::cos(t), 6 * std::cos(2 * t), -0.75 * std::sin(1.5 * t));
  };
  auto d2 = [](double t) {
    return Eigen::Vector3d(-4 * std::sin(t), -12 * std::sin(2 * t), -1.125 * std::cos(1.5 * t));
  };
  auto d3 = [](double t) {
    return Eigen::Vector3d(-4 * std::cos(t), -24 * std::cos(2 * t), 1.6875 * std::sin(1.5 * t));
  };
  auto ref = [&](double t) { return flat.evaluate(p(t), d1(t), d2(t), d3(t)); };
  for (double t = 0.0; t < 6.0; t += 0.41) {
    const ReferenceSample r = ref(t);
    const Eigen::Vector3d z = r.state.world_q_body * Eigen::Vector3d::UnitZ();
    EXPECT_LT((model.acceleration(d1(t), z, r.input.thrust) - d2(t)).norm(),
              kAccelerationTolerance);
    // Zero yaw in the Hopf sense: the quaternion has no z component.
    EXPECT_NEAR(r.state.world_q_body.z(), 0.0, 1e-12);
    const double h = 1e-5;
    const Eigen::Quaterniond qp = ref(t + h).state.world_q_body, qm = ref(t - h).state.world_q_body;
    const Eigen::Vector3d omega_fd = logQuaternion(qm.conjugate() * qp) / (2 * h);
    EXPECT_LT((omega_fd - r.input.body_rate).norm(), kRateTolerance) << t;
  }
}

// With a time-varying heading the rates must still equal R^T R'.
TEST(FlatReference, YawedRatesMatchFiniteDifferences) {
  constexpr double kRateTolerance = 1e-5;  // rad/s
  const FlatReference flat(dragParams());
  auto ref = [&](double t) {
    const Eigen::Vector3d v(2 * std::cos(t), -std::sin(t), 0.3 * std::cos(2 * t));
    const Eigen::Vector3d a(-2 * std::sin(t), -std::cos(t), -0.6 * std::sin(2 * t));
    const Eigen::Vector3d j(-2 * std::cos(t), std::sin(t), -1.2 * std::cos(2 * t));
    return flat.evaluate(Eigen::Vector3d::Zero(), v, a, j, 0.7 * t + 0.2, 0.7);
  };
  for (double t = 0.0; t < 6.0; t += 0.37) {
    const double h = 1e-5;
    const Eigen::Vector3d omega_fd =
        logQuaternion(ref(t - h).state.world_q_body.conjugate() * ref(t + h).state.world_q_body) /
        (2 * h);
    EXPECT_LT((omega_fd - ref(t).input.body_rate).norm(), kRateTolerance) << t;
  }
}

TEST(FlatReference, ContinuesPastTrajectoryEndWithConstantAcceleration) {
  core::PolynomialPiece piece;
  piece.duration = 1.0;
  piece.coeffs = Eigen::Matrix<double, 3, Eigen::Dynamic>::Zero(3, 6);
  piece.coeffs(0, 1) = 2.0;  // x = 2 t + t^2 + t^5 (the t^5 term must not be extrapolated)
  piece.coeffs(0, 2) = 1.0;
  piece.coeffs(0, 5) = 1.0;
  auto trajectory = std::make_shared<const core::PiecewisePolynomial>(
      0.0, std::vector<core::PolynomialPiece>{piece});
  const auto ref = FlatReference(dragParams()).forTrajectory(trajectory);
  // End state: x = 4, v = 2 + 2 + 5 = 9, a = 2 + 20 = 22.
  const ReferenceSample r = ref(1.5);
  EXPECT_NEAR(r.state.p_world.x(), 4.0 + 9.0 * 0.5 + 0.5 * 22.0 * 0.25, 1e-12);
  EXPECT_NEAR(r.state.v_world.x(), 9.0 + 22.0 * 0.5, 1e-12);
  EXPECT_NEAR(ref(0.5).state.p_world.x(), 1.0 + 0.25 + 0.03125, 1e-12);  // inside: exact
}

}  // namespace
}  // namespace racer::control
