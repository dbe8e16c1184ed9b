#!/usr/bin/env python3
"""Publish JointState, TaskStatus and WholeBodyPlan at a fixed rate with sequence numbers.

Usage: rate_publisher.py RATE_HZ DURATION_S. Waits until each topic has a subscriber, then
prints ``publishing``, publishes message k with k encoded in every type (JointState.position[0],
TaskStatus.task_id, WholeBodyPlan.dt) and prints ``published N`` at the end.
"""

import sys
import time

import rclpy
from hrp2_interfaces.msg import TaskStatus, WholeBodyPlan
from sensor_msgs.msg import JointState

rate, duration = float(sys.argv[1]), float(sys.argv[2])
rclpy.init()
node = rclpy.create_node('rate_publisher')
pubs = {'/test/joints': node.create_publisher(JointState, '/test/joints', 100),
        '/test/status': node.create_publisher(TaskStatus, '/test/status', 100),
        '/test/plan': node.create_publisher(WholeBodyPlan, '/test/plan', 100)}
deadline = time.monotonic() + 30
while any(p.get_subscription_count() == 0 for p in pubs.values()):
    if time.monotonic() > deadline:
        sys.exit('no subscriber appeared')
    time.sleep(0.05)
time.sleep(0.5)  # let the reliable readers finish matching
print('publishing', flush=True)
names = [f'j{i}' for i in range(30)]
n = int(rate * duration)
start = time.monotonic()
for k in range(n):
    pubs['/test/joints'].publish(JointState(name=names, position=[float(k)] + [0.5] * 29))
    pubs['/test/status'].publish(TaskStatus(task_id=str(k), task='stepover', state=1,
                                            progress=k / n))
    pubs['/test/plan'].publish(WholeBodyPlan(task_id='p', dt=float(k),
                                             com=[float(k), 1.0, 2.0]))
    time.sleep(max(0.0, start + (k + 1) / rate - time.monotonic()))
print(f'published {n}', flush=True)
time.sleep(1.0)
node.destroy_node()
rclpy.try_shutdown()
