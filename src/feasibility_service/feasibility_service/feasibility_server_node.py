"""Node ``feasibility_server``: ``/feasibility/check`` answers from the feasibility database.

The database (``share/feasibility_service/data/feasibility_db.json``, or the ``database``
parameter) is loaded once and checked against the current URDF: a database computed for
another model is refused with a message to rebuild it, and the node then answers every
request with feasible=false and that message. Feasible iff h <= h_max(w) - margin (the margin
is stored in the database, 5 mm by default). NaN, negative or out-of-grid values get
feasible=false and a message naming the value and the valid range.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from hrp2_interfaces.srv import CheckFeasibility
from rclpy.node import Node

from feasibility_service.database import (
    DatabaseModelMismatch, FeasibilityDatabase, QueryError, default_path)
from hrp2_description.node_main import run_node, service_guard
from hrp2_description.parameters import Param, declare


@dataclasses.dataclass(frozen=True)
class FeasibilityServerConfig:
    """Parameters."""

    database: str  # path of the database JSON; '' = the shipped one


PARAMETERS = (
    Param('database', '', "path of the feasibility database JSON ('' = the shipped one)"),
)


class FeasibilityServer(Node):
    """Serves /feasibility/check."""

    def __init__(self) -> None:
        super().__init__('feasibility_server')
        self.config = FeasibilityServerConfig(**declare(self, PARAMETERS))
        path = Path(self.config.database) if self.config.database else default_path()
        self.db: FeasibilityDatabase | None = None
        self.load_error = ''
        try:
            self.db = FeasibilityDatabase.load(path)
            meta = self.db.db['metadata']
            self.get_logger().info(
                f'loaded {path}: {len(self.db.depths)} depths, built {meta["date"]}')
        except (DatabaseModelMismatch, FileNotFoundError) as exc:
            self.load_error = str(exc)
            self.get_logger().error(self.load_error)
        self.create_service(CheckFeasibility, '/feasibility/check', service_guard(
            self.get_logger(), '/feasibility/check', self.check))

    def check(self, request: CheckFeasibility.Request,
              response: CheckFeasibility.Response) -> CheckFeasibility.Response:
        """Answer one request (see module docstring)."""
        if self.db is None:
            response.feasible = False
            response.message = self.load_error
            return response
        try:
            answer = self.db.query(request.depth, request.height)
        except QueryError as exc:
            response.feasible = False
            response.message = str(exc)
            return response
        response.feasible = answer.feasible
        response.max_height_for_depth = answer.max_height_for_depth
        response.max_depth_for_height = answer.max_depth_for_height
        response.step_length_vo1 = answer.step_length_vo1
        response.step_length_vo2 = answer.step_length_vo2
        response.waist_x_vo1, response.waist_z_vo1 = answer.waist_x_vo1, answer.waist_z_vo1
        response.waist_x_vo2, response.waist_z_vo2 = answer.waist_x_vo2, answer.waist_z_vo2
        response.message = answer.message
        return response


def main(args: list[str] | None = None) -> None:
    """Entry point of ``ros2 run feasibility_service feasibility_server``."""
    run_node(FeasibilityServer, args)
