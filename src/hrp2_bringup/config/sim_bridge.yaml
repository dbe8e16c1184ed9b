# sim_bridge: every parameter at its default (--ros-args --params-file FILE)
/**:
  ros__parameters:
    # world to build; one of stand, stepover, pivot
    scenario: "stand"
    # wait for the command of each tick before stepping; any bool
    lockstep: true
    # wall time to wait for a command before holding the last one and counting a miss [s]; 0.01 to 60 s
    lockstep_timeout_s: 0.5
    # without lockstep: simulated over wall time (0 = as fast as possible); 0 to 100
    real_time_factor: 1.0
    # with lockstep: the first step waits until the node of this name subscribes to every per-tick state topic ("" = no wait); any string
    recorder_node: ""
    # /visualization/scene every N ticks [ticks]; 1 to 100000 ticks
    marker_period_ticks: 20
    # /sim/status every N ticks [ticks]; 1 to 100000 ticks
    status_period_ticks: 20
    # step-over box: size along x [m]; 0.005 to 1 m
    obstacle_depth: 0.05
    # step-over box: height [m]; 0.005 to 1 m
    obstacle_height: 0.15
    # step-over box: size along y [m]; 0.01 to 3 m
    obstacle_width: 0.6
    # step-over box: x of its centre (the near face is at obstacle_x - obstacle_depth / 2, at least 0.16 m) [m]; 0.15 to 5 m
    obstacle_x: 0.4
    # pivot box: size along y (between the hands) [m]; 0.05 to 1 m
    object_width: 0.35
    # pivot box: size along x [m]; 0.05 to 1 m
    object_depth: 0.2
    # pivot box: height [m]; 0.1 to 2 m
    object_height: 1.2
    # pivot box: mass [kg]; 0.1 to 50 kg
    object_mass: 3.0
    # pivot box: x of its centre (its near face at least 0.16 m) [m]; 0.15 to 5 m
    object_x: 0.32
    # pivot box welded to the world (controller tests only); any bool
    object_fixed: false
