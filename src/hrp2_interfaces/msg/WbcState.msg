# Whole-body controller state, published every control tick (5 ms).
std_msgs/Header header
geometry_msgs/Point com                 # measured CoM, frame world [m]
geometry_msgs/Point com_reference       # CoM reference, frame world [m]
geometry_msgs/Point static_balancing_point  # Harada static balancing point on the floor [m]
geometry_msgs/Point balancing_point_reference  # where the controller keeps it: the plan's CoM
                                        # reference xy (the support centre, or where the
                                        # plan leans) [m]
geometry_msgs/Point balance_shift       # CoM reference shift that puts it there (hand forces) [m]
geometry_msgs/Point[] support_polygon   # convex hull of the support soles, CCW, z = floor [m]
float64 com_margin                      # signed distance of CoM xy inside the polygon [m]
float64 qp_solve_time                   # [s]
int32 qp_iterations
string qp_status
string[] task_names
float64[] task_errors                   # norm of each task error [m or rad]
float64[] hand_forces                   # filtered grasp-normal force per hand (l, r) [N]
string phase
string task_id
float64 plan_progress                   # [0..1]; 0 when idle
