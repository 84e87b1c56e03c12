# msvs' loop as the bridge sees it (docs/ros2-bridge.md), published on /msvs/state.
std_msgs/Header header
# IDLE, REFERENCE, SERVOING, CONVERGED, FAULT, ... (msvs' LoopState)
string loop_state
# the docking phase (servo, approach, ...), "" outside docking
string phase
# the base's state as msvs' CAN worker reports it (NORMAL, FAULT, ...)
string base_state
float64 photometric_error
# the goal (the reference's pose) estimated in the odometry frame: x, y (m), yaw (rad)
float64 goal_x
float64 goal_y
float64 goal_yaw
# the twist msvs sent the base (m/s, rad/s)
float64 v_sent
float64 w_sent
# a bridge cmd_vel is in force (IDLE only)
bool teleop_active
uint32 faults
