# One contact between two simulation geoms.
string geom1
string geom2
string body1
string body2
string kind                             # "robot_obstacle" | "robot_object" | "robot_floor" |
                                        # "robot_self" (leg on leg) | "sole_floor" (the
                                        # support) | "object_floor"
geometry_msgs/Point position            # frame world [m]
float64 distance                        # penetration (negative) [m]
float64 normal_force                    # [N]
