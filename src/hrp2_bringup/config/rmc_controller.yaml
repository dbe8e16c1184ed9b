# rmc_controller: every parameter at its default (--ros-args --params-file FILE)
/**:
  ros__parameters:
    # wall time without /sim/robot_state before an executing plan aborts [s]; 0.05 to 600 s
    state_timeout_s: 5.0
    # a plan aborts when the CoM is this far outside the support polygon [m]; 0 to 0.5 m
    com_abort_margin_m: 0.02
    # add the static joint torques / kp to the commands; any bool
    gravity_feedforward: true
    # shift the CoM for the hand forces (static balancing point at the plan's CoM reference); off only for comparisons; any bool
    static_balancing: true
    # both palms yield together to an unequal squeeze of the box; off only for comparisons; any bool
    sideways_compliance: true
    # matched /joint_commands subscribers before the first command (the task scripts pass 2: the sim and the recorder); 0 to 100
    command_subscribers: 0
