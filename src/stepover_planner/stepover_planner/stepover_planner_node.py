"""Node ``stepover_planner``: minimal for now (issue #2 foundation); see issue #6

It offers its services of DESIGN §6 and answers every request with a refusal that says
the feature is not implemented yet, so that callers get a clear response instead of a hang.
"""

from __future__ import annotations

from rclpy.node import Node

from hrp2_interfaces.srv import RequestStepOver
from std_srvs.srv import Trigger
from hrp2_description.node_main import run_node

NOT_IMPLEMENTED = 'stepover_planner: not implemented yet (see issue #6)'


class StepOverPlanner(Node):
    """Placeholder node that refuses every request with a clear message."""

    def __init__(self) -> None:
        super().__init__('stepover_planner')
        self.create_service(RequestStepOver, '/stepover/request', self._refuse)
        self.create_service(Trigger, '/stepover/cancel', self._refuse)
        self.get_logger().warning(NOT_IMPLEMENTED)

    def _refuse(self, request, response):
        for field in ('accepted', 'success', 'feasible'):
            if hasattr(response, field):
                setattr(response, field, False)
        response.message = NOT_IMPLEMENTED
        return response


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run stepover_planner stepover_planner``."""
    run_node(StepOverPlanner, args)
