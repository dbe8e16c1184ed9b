"""MuJoCo simulation of the HRP-2-like robot as a ROS 2 node (lockstep, 1 kHz physics)."""
