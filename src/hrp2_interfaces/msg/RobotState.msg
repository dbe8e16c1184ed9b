# One instant of the simulated robot: everything rmc_controller reads, in one message.
# sim_bridge publishes it first each tick, before the standard /joint_states, /odom and
# /ft topics that carry the same numbers, so the controller takes one message per tick, not six.
std_msgs/Header header                  # stamp t_k; frame world
string[] joint_names
float64[] joint_positions               # [rad]
float64[] joint_velocities              # [rad/s]
geometry_msgs/Pose base_pose            # base_link in world (as /odom)
string[] wrench_frames                  # l_ankle, r_ankle, l_wrist, r_wrist (as /ft/<frame>)
geometry_msgs/Wrench[] wrenches         # in each sensor frame, as on the /ft topics [N, N m]
