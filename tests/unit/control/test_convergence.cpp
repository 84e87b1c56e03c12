// The loop's convergence and stall tests and the docking estimate's planar maths (control/).
#include <gtest/gtest.h>

#include <cmath>

#include "msvs/control/convergence.hpp"
#include "msvs/control/dock_estimate.hpp"

namespace msvs {
namespace {

constexpr double kDeg = 3.14159265358979 / 180.0;

TEST(GoalWindow, SettledNeedsAFullWindowInsideTheThresholds) {
  GoalWindow w(8);
  for (int k = 0; k < 3; ++k) w.push({0.001, 0.0, 0.1 * kDeg});
  EXPECT_FALSE(w.settled(4, 0.005, 0.5 * kDeg)) << "three goals are not a window of four";
  w.push({0.001, 0.0, 0.1 * kDeg});
  EXPECT_TRUE(w.settled(4, 0.005, 0.5 * kDeg));
  EXPECT_FALSE(w.settled(4, 0.0005, 0.5 * kDeg)) << "1 mm is not inside 0.5 mm";
  EXPECT_FALSE(w.settled(4, 0.005, 0.05 * kDeg)) << "0.1 deg is not inside 0.05 deg";
}

TEST(GoalWindow, AnOscillationThroughTheGoalIsNotConvergence) {
  GoalWindow w(8);
  // Mean zero, but every goal 2 cm off: the mean magnitude is above 3 x 5 mm.
  for (int k = 0; k < 4; ++k) w.push({k % 2 == 0 ? 0.02 : -0.02, 0.0, 0.0});
  EXPECT_NEAR(w.mean(4).norm(), 0.0, 1e-12);
  EXPECT_FALSE(w.settled(4, 0.005, 0.5 * kDeg));
}

TEST(GoalWindow, OnlyTheNewestGoalsCountAndTheRingWraps) {
  GoalWindow w(4);
  for (int k = 0; k < 10; ++k) w.push({0.5, 0.0, 0.0});  // far, then wrapped over
  for (int k = 0; k < 3; ++k) w.push({0.0, 0.001, 0.0});
  EXPECT_EQ(w.size(), 4U);
  EXPECT_TRUE(w.settled(3, 0.005, 0.5 * kDeg));
  EXPECT_FALSE(w.settled(4, 0.005, 0.5 * kDeg)) << "the fourth newest is the far one";
  EXPECT_NEAR(w.mean(2).y(), 0.001, 1e-15);
  w.clear();
  EXPECT_EQ(w.size(), 0U);
  EXPECT_FALSE(w.settled(1, 1.0, 1.0));
}

TEST(StallDetector, JitterAroundZeroIsAStallASteadyApproachIsNot) {
  StallDetector s(16);
  for (int k = 0; k < 8; ++k) s.push({k % 2 == 0 ? 0.002 : -0.002, 0.0});
  EXPECT_TRUE(s.still(8, 0.001, 0.001));
  for (int k = 0; k < 8; ++k) s.push({0.003, 0.0});  // a systematic approach
  EXPECT_FALSE(s.still(8, 0.001, 0.001));
  for (int k = 0; k < 8; ++k) s.push({0.0, k % 2 == 0 ? 0.05 : -0.05});  // mean 0, magnitude 50x
  EXPECT_FALSE(s.still(8, 0.001, 0.001)) << "an oscillation through zero is not a fixed point";
  EXPECT_FALSE(s.still(0, 1, 1));
}

TEST(DockEstimate, OdometryMotionIsComposedInTheEstimatesFrame) {
  // The base drove 0.1 m straight ahead in odometry frame a (heading 90 deg in the odometry frame):
  // from a goal-frame pose with heading 0 that is +0.1 m along the goal's x.
  const OdomPose a{1.0, 2.0, 90 * kDeg}, b{1.0, 2.1, 90 * kDeg};
  PlanarPose p = advance({-0.5, 0.02, 0.0}, a, b);
  EXPECT_NEAR(p.x, -0.4, 1e-12);
  EXPECT_NEAR(p.y, 0.02, 1e-12);
  EXPECT_NEAR(p.yaw, 0.0, 1e-12);
  // The same motion from a pose turned by 90 degrees goes along the goal's y; a turn adds yaw.
  p = advance({0.0, 0.0, 90 * kDeg}, a, OdomPose{1.0, 2.1, 100 * kDeg});
  EXPECT_NEAR(p.x, 0.0, 1e-12);
  EXPECT_NEAR(p.y, 0.1, 1e-12);
  EXPECT_NEAR(p.yaw, 100 * kDeg, 1e-12);
}

TEST(DockEstimate, TwistPredictionAndBlend) {
  const PlanarPose p = advance_by_twist({0, 0, 0}, 0.1, 0.0, 2.0);
  EXPECT_NEAR(p.x, 0.2, 1e-12);
  EXPECT_NEAR(p.y, 0.0, 1e-12);
  // Turning: the midpoint heading bends the step towards +y.
  const PlanarPose q = advance_by_twist({0, 0, 0}, 0.1, 0.2, 1.0);
  EXPECT_GT(q.y, 0.0);
  EXPECT_NEAR(q.yaw, 0.2, 1e-12);
  const PlanarPose m = blend({0, 0, 0}, {1, -2, 0.5}, 0.25);
  EXPECT_NEAR(m.x, 0.25, 1e-12);
  EXPECT_NEAR(m.y, -0.5, 1e-12);
  EXPECT_NEAR(m.yaw, 0.125, 1e-12);
}

TEST(DockEstimate, CameraPoseAndPlanarPoseAreInverse) {
  // A camera looking forward 0.2 m ahead of the base centre, 0.3 m up (x forward on the base,
  // z forward on the camera).
  Pose bMc = Pose::Identity();
  bMc.linear() << 0, 0, 1, -1, 0, 0, 0, -1, 0;
  bMc.translation() = Eigen::Vector3d(0.2, 0.0, 0.3);
  const PlanarPose p{-0.35, 0.08, -7 * kDeg};
  const Pose cMcd = camera_pose(p, bMc);
  const PlanarPose back = planar_pose(cMcd, bMc);
  EXPECT_NEAR(back.x, p.x, 1e-12);
  EXPECT_NEAR(back.y, p.y, 1e-12);
  EXPECT_NEAR(back.yaw, p.yaw, 1e-12);
  // The camera's motion has no vertical part and its rotation is about the camera's y (the base's z).
  EXPECT_NEAR(cMcd.translation().y(), 0.0, 1e-12);
  const Eigen::AngleAxisd aa(cMcd.linear());
  EXPECT_NEAR(std::abs(aa.axis().y()), 1.0, 1e-9);
  EXPECT_NEAR(aa.angle(), 7 * kDeg, 1e-9);
}

}  // namespace
}  // namespace msvs
