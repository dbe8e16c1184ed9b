# A whole-body reference sampled every dt, executed by rmc_controller.
# All poses in frame world. Every per-sample array has the same length N
# (poses: N elements; vectors: N elements).
uint8 SUPPORT_DOUBLE=0
uint8 SUPPORT_LEFT=1
uint8 SUPPORT_RIGHT=2

std_msgs/Header header
string task_id
float64 dt                              # sample period [s]
geometry_msgs/Point[] com               # centre-of-mass reference [m]
geometry_msgs/Pose[] waist              # base_link pose reference
geometry_msgs/Pose[] left_foot          # l_sole pose reference
geometry_msgs/Pose[] right_foot         # r_sole pose reference
geometry_msgs/Pose[] left_hand          # l_gripper pose reference
geometry_msgs/Pose[] right_hand         # r_gripper pose reference
uint8[] support                         # SUPPORT_* per sample
bool[] hands_active                     # hands tracked (true) or free posture (false), per sample
# Hand impedance (paper eq. 4) per sample
bool[] impedance_enabled
float64[] impedance_force               # desired internal force f_xd [N]
float64[] impedance_mass                # m [kg]
float64[] impedance_damping             # c [N*s/m]
string[] phase                          # phase name per sample
