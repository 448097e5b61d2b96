# One motion of a motion program (the keys of docs/motion_programs.md, in SI units).
# Positions and orientations are of the tool point in the goal's frame_id. An empty array or
# a 0 number means "not given": the program's, then the planner's default applies.

string TYPE_LIN=lin
string TYPE_CIRC=circ
string TYPE_PTP=ptp

string type                       # lin, circ or ptp
string name                       # a label for messages, feedback and the timing table

float64[] position                # m, 3 values: the target position (lin, circ, ptp to a pose)
float64[] orientation_xyzw        # 4 values: the target orientation; empty keeps the start's
float64[] interim_position        # m, 3 values: a point the arc passes through (circ)
float64[] center                  # m, 3 values: the arc's centre instead (circ)
float64[] joints                  # rad, 6 values, UR joint order: ptp to joints, not a pose

float64 blend_radius              # m: leave this far before the target into the next motion
float64 duration                  # s: the quintic time law from rest to rest instead of limits

float64 max_linear_speed          # m/s
float64 max_linear_acceleration   # m/s^2
float64 max_linear_jerk           # m/s^3
float64 max_angular_speed         # rad/s
float64 max_angular_acceleration  # rad/s^2
float64 max_angular_jerk          # rad/s^3
float64[] max_joint_speed         # rad/s, 1 value or 6 (UR joint order)
float64[] max_joint_acceleration  # rad/s^2, 1 value or 6
