# pivot_manager: every parameter at its default (--ros-args --params-file FILE)
/**:
  ros__parameters:
    # the box to pivot: size along y (between the hands) [m]; 0.05 to 1 m
    object_width: 0.35
    # the box to pivot: size along x [m]; 0.05 to 1 m
    object_depth: 0.2
    # the box to pivot: height [m]; 0.1 to 2 m
    object_height: 1.2
