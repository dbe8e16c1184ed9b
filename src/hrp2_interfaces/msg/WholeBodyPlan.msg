# A whole-body reference sampled every dt, executed by rmc_controller.
# All poses in frame world. Every per-sample array has N samples, stored flat, sample after
# sample: a point is 3 numbers (x y z), a pose 7 (x y z qx qy qz qw), so com has 3N and
# each pose array 7N values (flat arrays: a 9000-sample plan decodes in under a millisecond,
# where Point[]/Pose[] took a quarter of a second and stalled the controller's executor).
uint8 SUPPORT_DOUBLE=0
uint8 SUPPORT_LEFT=1
uint8 SUPPORT_RIGHT=2

std_msgs/Header header
string task_id
float64 dt                              # sample period [s]
float64[] com                           # centre-of-mass reference [m], 3N
float64[] waist                         # base_link pose reference, 7N
float64[] left_foot                     # l_sole pose reference, 7N
float64[] right_foot                    # r_sole pose reference, 7N
float64[] left_hand                     # l_gripper pose reference, 7N (or empty)
float64[] right_hand                    # r_gripper pose reference, 7N (or empty)
uint8[] support                         # SUPPORT_* per sample
bool[] hands_active                     # hands tracked (true) or free posture (false), per sample
# Hand impedance (paper eq. 4) per sample
bool[] impedance_enabled
float64[] impedance_force               # desired internal force f_xd [N]
float64[] impedance_mass                # m [kg]
float64[] impedance_damping             # c [N*s/m]
string[] phase                          # phase name per sample
# Posture references of some upper-body joints (chest, head, arms): k joint names and k values
# per sample (k N, sample after sample) [rad]; the joints not named keep the controller's
# half-sitting posture. Both empty: all of them.
string[] posture_joints
float64[] posture
