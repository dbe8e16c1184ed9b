#!/usr/bin/env python3
"""A peer process for the interface tests: answers a service and echoes topics.

- ``/peer/check`` (CheckFeasibility): returns feasible = depth < height, and copies
  depth into max_height_for_depth and height into max_depth_for_height, so that the
  caller can check every field crossed the wire.
- republishes ``/peer/plan_in`` (WholeBodyPlan) on ``/peer/plan_out`` and
  ``/peer/joints_in`` (JointState) on ``/peer/joints_out`` unchanged.
"""

import rclpy
from hrp2_interfaces.msg import WholeBodyPlan
from hrp2_interfaces.srv import CheckFeasibility
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState


class Peer(Node):
    def __init__(self):
        super().__init__('peer')
        self.create_service(CheckFeasibility, '/peer/check', self.check)
        plan_pub = self.create_publisher(WholeBodyPlan, '/peer/plan_out', 10)
        joint_pub = self.create_publisher(JointState, '/peer/joints_out', 10)
        self.create_subscription(WholeBodyPlan, '/peer/plan_in', plan_pub.publish, 10)
        self.create_subscription(JointState, '/peer/joints_in', joint_pub.publish, 10)

    def check(self, request, response):
        response.feasible = request.depth < request.height
        response.max_height_for_depth = request.depth
        response.max_depth_for_height = request.height
        response.message = f'echo {request.depth:.3f} {request.height:.3f}'
        return response


def main():
    rclpy.init()
    node = Peer()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
