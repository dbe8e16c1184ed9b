# recorder: every parameter at its default (--ros-args --params-file FILE)
/**:
  ros__parameters:
    # bag directory to create (must not hold a bag already); any string
    output_dir: "bag"
    # how often to look for new topics [s]; 0.01 to 10 s
    discovery_period_s: 0.1
    # how often to take what has arrived [s]; 0.001 to 1 s
    drain_period_s: 0.01
    # subscription queue depth [messages]; 10 to 1e+06 messages
    queue_depth: 5000
    # topic names not to record; any string[]
    exclude: [""]
