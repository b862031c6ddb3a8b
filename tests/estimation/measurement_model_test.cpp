#include "racer/estimation/measurement_model.h"

#include <gtest/gtest.h>

namespace racer::estimation {
namespace {

TEST(MeasurementModel, TransformsPointAndRotatesCovariance) {
  // Camera looking forward along body x: camera z -> body x, camera x -> body -y, y -> -z.
  Eigen::Isometry3d body_T_camera = Eigen::Isometry3d::Identity();
  body_T_camera.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  Eigen::Isometry3d world_T_body = Eigen::Isometry3d::Identity();
  world_T_body.translation() = Eigen::Vector3d(1, 2, 3);
  world_T_body.linear() = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const DetectionNoise noise;
  const Eigen::Vector3d p_camera(0.5, -0.2, 4.0);
  const PositionMeasurement m =
      cameraToWorldMeasurement(p_camera, 2.5, world_T_body, body_T_camera, noise);
  EXPECT_DOUBLE_EQ(m.t, 2.5);
  // body = (4, -0.5, 0.2); world = (1, 2, 3) + Rz(90) body = (1 + 0.5, 2 + 4, 3.2).
  EXPECT_LT((m.position_world - Eigen::Vector3d(1.5, 6.0, 3.2)).norm(), 1e-12);
  // Depth (camera z) maps to world +y: the largest variance is along y.
  const double sd = noise.floor + noise.depth_quadratic * 16.0;
  const double sl = noise.floor + noise.lateral_linear * 4.0;
  EXPECT_NEAR(m.covariance_world(1, 1), sd * sd, 1e-15);
  EXPECT_NEAR(m.covariance_world(0, 0), sl * sl, 1e-15);
  EXPECT_NEAR(m.covariance_world(2, 2), sl * sl, 1e-15);
  EXPECT_NEAR(m.covariance_world(0, 1), 0.0, 1e-15);
  std::string why;
  EXPECT_TRUE(noise.isValid(&why));
  DetectionNoise bad;
  bad.floor = 0.0;
  EXPECT_FALSE(bad.isValid(&why));
}

}  // namespace
}  // namespace racer::estimation
