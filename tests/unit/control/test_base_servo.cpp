// The 2-DoF base law: the base-to-camera twist map, the reduced Levenberg-Marquardt step on
// synthetic normal equations whose answer is known, the limits and the refusal of bad values.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "msvs/control/base_servo.hpp"

namespace msvs {
namespace {

// Camera 0.3 m ahead of the base centre and 0.2 m up, looking forward: a forward base velocity is
// the camera's optical-axis velocity; a yaw rate (base z up = camera -y) also moves the camera to
// the base's left (camera -x) at 0.3 m/s per rad/s.
TEST(BaseToCamera, TwistMapOfAForwardLookingCamera) {
  const Mat63 J = base_to_camera_jacobian(camera_on_base(0.3, 0.0, 0.2));
  Vec6 vx, vy, wz;
  vx << 0, 0, 1, 0, 0, 0;
  vy << -1, 0, 0, 0, 0, 0;
  wz << -0.3, 0, 0, 0, -1, 0;
  EXPECT_TRUE(J.col(0).isApprox(vx, 1e-12)) << J.col(0).transpose();
  EXPECT_TRUE(J.col(1).isApprox(vy, 1e-12)) << J.col(1).transpose();
  EXPECT_TRUE(J.col(2).isApprox(wz, 1e-12)) << J.col(2).transpose();
}

// Normal equations of a photometric error that a planar base offset p = (x, y, yaw) explains
// exactly: H = L^T L, g = L^T L J p for a random full-rank L.
DvsStep normal_equations(const Mat63& J, const Eigen::Vector3d& p, unsigned seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Matrix<double, 200, 6> L;
  for (int i = 0; i < L.rows(); ++i)
    for (int j = 0; j < 6; ++j) L(i, j) = n(gen);
  DvsStep s;
  s.H = L.transpose() * L;
  s.g = s.H * (J * p);
  return s;
}

TEST(BaseServo, TheStepEstimatesTheGoalAndCommandsTowardsIt) {
  BaseServoConfig cfg;
  cfg.mu = 1e-6;
  BaseServo servo;
  ASSERT_TRUE(servo.configure(cfg).ok());
  const Mat63 J = base_to_camera_jacobian(cfg.bMc);
  const Eigen::Vector3d p(0.01, 0.0, 0.02);  // 1 cm and 0.02 rad to undo, nothing sideways
  BaseServoStep out;
  const double dt = 0.1;
  ASSERT_TRUE(servo.step(normal_equations(J, p, 3), dt, out).ok());
  EXPECT_TRUE(out.goal.isApprox(-p, 1e-4)) << out.goal.transpose();
  // The paper's gains: 0.1 of the translation and 0.05 of the rotation per cycle.
  EXPECT_NEAR(out.command.v, -0.1 * 0.01 / dt, 1e-7);
  EXPECT_NEAR(out.command.w, -0.05 * 0.02 / dt, 1e-7);
  EXPECT_FALSE(out.limited);
  EXPECT_DOUBLE_EQ(servo.last().v, out.command.v);
}

// A sideways offset the base cannot take: the goal estimate shows it, the command does not pretend.
TEST(BaseServo, ASidewaysOffsetIsSeenInTheGoalEstimate) {
  BaseServoConfig cfg;
  cfg.mu = 1e-6;
  BaseServo servo;
  ASSERT_TRUE(servo.configure(cfg).ok());
  const Mat63 J = base_to_camera_jacobian(cfg.bMc);
  const Eigen::Vector3d p(0.0, 0.05, 0.0);
  BaseServoStep out;
  ASSERT_TRUE(servo.step(normal_equations(J, p, 5), 0.1, out).ok());
  EXPECT_NEAR(out.goal.y(), -0.05, 1e-5);
  EXPECT_NEAR(out.goal.x(), 0.0, 1e-5);
}

TEST(BaseServo, LimitsBoundTheCommandAndItsChange) {
  BaseServoConfig cfg;
  BaseServo servo;
  ASSERT_TRUE(servo.configure(cfg).ok());
  const Mat63 J = base_to_camera_jacobian(cfg.bMc);
  BaseServoStep out;
  const double dt = 0.05;
  // 3 m to go: far past every limit; from rest the acceleration bound decides.
  ASSERT_TRUE(servo.step(normal_equations(J, Eigen::Vector3d(3.0, 0, 1.0), 7), dt, out).ok());
  EXPECT_TRUE(out.limited);
  EXPECT_NEAR(std::abs(out.command.v), cfg.limits.a_max * dt, 1e-12);
  EXPECT_NEAR(std::abs(out.command.w), cfg.limits.alpha_max * dt, 1e-12);
  for (int k = 0; k < 200; ++k)
    ASSERT_TRUE(servo.step(normal_equations(J, Eigen::Vector3d(3.0, 0, 1.0), 7), dt, out).ok());
  EXPECT_NEAR(std::abs(out.command.v), cfg.limits.v_max, 1e-12);
  EXPECT_NEAR(std::abs(out.command.w), cfg.limits.w_max, 1e-12);
}

TEST(BaseServo, BadValuesGiveAnErrorAndAZeroCommand) {
  BaseServo servo;
  ASSERT_TRUE(servo.configure({}).ok());
  BaseServoStep out;
  DvsStep s;
  s.H = Mat6::Identity();
  s.g = Vec6::Constant(std::numeric_limits<double>::quiet_NaN());
  EXPECT_FALSE(servo.step(s, 0.1, out).ok());
  EXPECT_EQ(out.command.v, 0.0);
  EXPECT_EQ(out.command.w, 0.0);
  s.g = Vec6::Zero();
  EXPECT_EQ(servo.step(s, 0.0, out).error().kind, ErrorKind::kBadInput);
  BaseServoConfig bad;
  bad.gain_v = 0;
  EXPECT_FALSE(servo.configure(bad).ok());
  bad = {};
  bad.limits.a_max = -1;
  EXPECT_FALSE(servo.configure(bad).ok());
}

TEST(LimitCommand, SaturatesThenBoundsTheChangePerCycle) {
  BaseLimits lim;  // 0.3 m/s, 0.5 rad/s, 0.5 m/s^2, 1 rad/s^2
  BaseCommand c{1.0, -1.0};
  EXPECT_TRUE(limit_command(c, {0.28, -0.45}, lim, 0.1));
  EXPECT_DOUBLE_EQ(c.v, 0.3);
  EXPECT_DOUBLE_EQ(c.w, -0.5);
  c = {-0.3, 0.5};
  EXPECT_TRUE(limit_command(c, {0.0, 0.0}, lim, 0.1));
  EXPECT_NEAR(c.v, -0.05, 1e-12);
  EXPECT_NEAR(c.w, 0.1, 1e-12);
  c = {0.01, 0.01};
  EXPECT_FALSE(limit_command(c, {0.0, 0.0}, lim, 0.1));
}

}  // namespace
}  // namespace msvs
