# feasibility_server: every parameter at its default (--ros-args --params-file FILE)
/**:
  ros__parameters:
    # path of the feasibility database JSON ('' = the shipped one); any string
    database: ""
