# What controller_node did for one command: published on ~/controller_state with every
# command it sends (each answered joint state, and the watchdog's stops), in the same order.
# Everything is in the law's base frame (header.frame_id, tf_prefix included), SI units.

# stamp: the joint state answered (the watchdog's stop: the last one answered).
std_msgs/Header header
# The cycle's status: ok, acceleration_limited, damped, saturated, holding, no_desired,
# input_stale, input_invalid or writer_conflict (the most severe condition of the cycle).
string status
# false for the watchdog's stop, which answers no joint state.
bool answers_joint_state

# The desired sample eq 52 used: its stamp (0: none), how far it was carried to
# header.stamp (s; holding: desired_timeout), and the carried pose and twist that the law
# took (pose NaN when the law did not run; twist zero when holding).
builtin_interfaces/Time desired_stamp
# The carry, to second order: the twist of the sample stamped desired_twist_stamp (the
# sample's own, or until it comes the newest one before it; 0: a zero twist) and its rate
# of change, estimated against the sample stamped desired_twist_rate_from (0: no rate).
# With these a reader recomputes desired_pose from the recorded samples exactly.
builtin_interfaces/Time desired_twist_stamp
builtin_interfaces/Time desired_twist_rate_from
float64 desired_carry
geometry_msgs/Pose desired_pose
geometry_msgs/Twist desired_twist
# m/s^2 and rad/s^2, base axes.
geometry_msgs/Accel desired_twist_rate

# ep (m) and eo (rad, Siciliano's 1/2 sum n x n_d), base axes; NaN when the law did not run.
geometry_msgs/Vector3 position_error
geometry_msgs/Vector3 orientation_error

# The joint velocity command sent, rad/s, joint order shoulder_pan .. wrist_3.
float64[6] command
# Factor (<= 1) the joint speed limits scaled eq 52's command by (1: not clamped).
float64 velocity_scale
# Smallest singular value of the Jacobian (NaN: not computed) and the damping on J^-1.
float64 sigma_min
float64 damping
# The acceleration ramp (max_joint_acceleration) changed the command.
bool acceleration_limited
# L was ill-conditioned and inverted with damping (orientation error near pi).
bool orientation_damped
