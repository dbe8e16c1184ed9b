"""Node ``pivot_manager``: minimal for now (issue #2 foundation); the pivot issue is not filed yet

It offers its services of DESIGN §6 and answers every request with a refusal that says
the feature is not implemented yet, so that callers get a clear response instead of a hang.
"""

from __future__ import annotations

from rclpy.node import Node

from hrp2_interfaces.srv import RequestPivot
from std_srvs.srv import Trigger
from hrp2_description.node_main import run_node

NOT_IMPLEMENTED = 'pivot_manager: not implemented yet (the pivot issue is not filed yet)'


class PivotManager(Node):
    """Placeholder node that refuses every request with a clear message."""

    def __init__(self) -> None:
        super().__init__('pivot_manager')
        self.create_service(RequestPivot, '/pivot/request', self._refuse)
        self.create_service(Trigger, '/pivot/cancel', self._refuse)
        self.get_logger().warning(NOT_IMPLEMENTED)

    def _refuse(self, request, response):
        for field in ('accepted', 'success', 'feasible'):
            if hasattr(response, field):
                setattr(response, field, False)
        response.message = NOT_IMPLEMENTED
        return response


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run pivot_manager pivot_manager``."""
    run_node(PivotManager, args)
