# A rigid box obstacle on the floor.
std_msgs/Header header            # frame_id: world
float64 depth                     # extent along x (walking direction) [m]
float64 height                    # extent along z [m]
float64 width                     # extent along y [m]
geometry_msgs/Pose pose           # centre of the box's bottom face, frame world
