// The docking pose estimate of a wheeled base (control/docking.hpp drives on it): the base's pose in
// the goal frame, predicted with the base's own dead reckoning and corrected by the image alignment
// with a complementary filter (the alignment's noise is averaged over a few frames). Pure planar
// maths; the loop supplies the odometry and the measurements.
#pragma once

#include "msvs/control/planar_tracker.hpp"
#include "msvs/hal/pose.hpp"

namespace msvs {

// A dead-reckoned pose of the base in the odometry's own (arbitrary) frame.
struct OdomPose {
  double x = 0, y = 0, yaw = 0;
};

// p moved by the base's motion from odometry pose a to b (expressed in a's frame, composed onto p).
PlanarPose advance(PlanarPose p, const OdomPose& a, const OdomPose& b);
// p moved by a twist held for dt (midpoint heading): the prediction without odometry.
PlanarPose advance_by_twist(PlanarPose p, double v_mps, double w_radps, double dt);
// p + k (m - p), per component.
PlanarPose blend(const PlanarPose& p, const PlanarPose& m, double k);

// The camera's relative pose cMcd of a planar base pose in the goal frame (the same mount bMc at
// both poses), and back.
Pose camera_pose(const PlanarPose& p, const Pose& bMc);
PlanarPose planar_pose(const Pose& cMcd, const Pose& bMc);

}  // namespace msvs
