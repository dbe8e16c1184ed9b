"""ROS-free pieces both tasks share: the whole-body plan type and its builders, task state
tracking, run statistics from a bag, time and control-period constants."""
