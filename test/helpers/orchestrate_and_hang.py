#!/usr/bin/env python3
"""Start a 3-node graph from a thread that then ends, write the node PIDs to a file, then
hang until killed (the nodes must outlive the thread, not the process)."""

import sys
import threading
import time

from hrp2_bringup.graph import Graph, NodeSpec

log_dir, pid_file = sys.argv[1], sys.argv[2]
graph = Graph(log_dir, use_sim_time=False)
specs = [NodeSpec('feasibility_service', 'feasibility_server',
                  wait_for_services=('/feasibility/check',)),
         NodeSpec('stepover_planner', 'stepover_planner',
                  wait_for_services=('/stepover/request',)),
         NodeSpec('rmc_controller', 'rmc_controller', wait_for_services=('/wbc/execute',))]
pids = []
starter = threading.Thread(target=lambda: pids.extend(graph.start(s).popen.pid for s in specs))
starter.start()
starter.join()
time.sleep(1.0)     # a death signal tied to the ended thread would have fired by now
with open(pid_file + '.tmp', 'w') as f:
    f.write(' '.join(map(str, pids)))
import os  # noqa: E402
os.rename(pid_file + '.tmp', pid_file)
while True:
    time.sleep(1)
