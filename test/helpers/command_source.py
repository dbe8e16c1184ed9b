"""An in-test command source for the sim bridge: answers each /joint_states with a command.

It is the test's stand-in for *a controller*, not for the bridge: the bridge under test is
the real node in its own process. Each command carries the stamp of the state it answers,
as the lockstep protocol requires.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from hrp2_description.joint_names import JOINT_NAMES
from hrp2_interfaces.msg import ContactArray, SimStatus
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class CommandSource:
    """Publishes ``policy(t, state)`` for every state; records what it sees.

    Args:
        node: the test's rclpy node (``graph.node``).
        policy: maps sim time [s] and the JointState to 30 joint targets (JOINT_NAMES order),
            or to a JointState to publish as is.
    """

    def __init__(self, node, policy: Callable[[float, JointState], object]) -> None:
        self.policy = policy
        self.time = -1.0
        self.states: list[JointState] = []
        self.odom: list[Odometry] = []
        self.status: SimStatus | None = None
        self.contacts: list[ContactArray] = []
        self.pub = node.create_publisher(JointState, '/joint_commands', QOS)
        node.create_subscription(JointState, '/joint_states', self._on_state, QOS)
        node.create_subscription(Odometry, '/odom', self.odom.append, QOS)
        node.create_subscription(SimStatus, '/sim/status', self._on_status, QOS)
        node.create_subscription(ContactArray, '/sim/contacts', self.contacts.append, QOS)

    def _on_status(self, msg: SimStatus) -> None:
        self.status = msg

    def _on_state(self, msg: JointState) -> None:
        self.time = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        self.states.append(msg)
        out = self.policy(self.time, msg)
        if out is None:
            return
        if not isinstance(out, JointState):
            out = JointState(name=list(JOINT_NAMES), position=[float(v) for v in out])
        out.header.stamp = msg.header.stamp
        self.pub.publish(out)

    def positions(self) -> np.ndarray:
        """Joint positions of every state received, one row each."""
        return np.array([s.position for s in self.states])
