"""Node ``rmc_controller``: minimal for now (issue #2 foundation); see issue #5

It offers its services of DESIGN §6 and answers every request with a refusal that says
the feature is not implemented yet, so that callers get a clear response instead of a hang.
"""

from __future__ import annotations

from rclpy.node import Node

from hrp2_interfaces.srv import ExecutePlan
from hrp2_description.node_main import run_node

NOT_IMPLEMENTED = 'rmc_controller: not implemented yet (see issue #5)'


class RmcController(Node):
    """Placeholder node that refuses every request with a clear message."""

    def __init__(self) -> None:
        super().__init__('rmc_controller')
        self.create_service(ExecutePlan, '/wbc/execute', self._refuse)
        self.get_logger().warning(NOT_IMPLEMENTED)

    def _refuse(self, request, response):
        for field in ('accepted', 'success', 'feasible'):
            if hasattr(response, field):
                setattr(response, field, False)
        response.message = NOT_IMPLEMENTED
        return response


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run rmc_controller rmc_controller``."""
    run_node(RmcController, args)
