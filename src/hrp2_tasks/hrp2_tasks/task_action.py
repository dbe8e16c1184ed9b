"""A long task as a ROS 2 action beside its services (``/stepover``, ``/pivot``).

The task nodes keep their request/cancel services; :class:`TaskAction` adds the action form
on top of the same code: a goal is started through the node's own request logic (a refusal
aborts the goal with the refusal's message, so a client always learns why), every task
status the node publishes becomes feedback (phase, progress, message) of the goal that owns
the task, the end of the task ends the goal (SUCCEEDED → succeeded; a cancel asked through
the action protocol → canceled; anything else → aborted, the message saying why), and a
cancel request runs the node's cancel (the task then ends on its own, in a safe state).

The goal runs as a coroutine of the node's executor and awaits a future that the status
callback completes: nothing blocks while the task runs.
"""

from __future__ import annotations

from typing import Any, Callable

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.task import Future

from hrp2_tasks.task_tracker import CANCELED, FAILED, SUCCEEDED

FINAL = (SUCCEEDED, FAILED, CANCELED)

# start(goal) -> (accepted, message, task_id, result fields known at the start)
Start = Callable[[Any], tuple[bool, str, str, dict]]
# cancel() -> (accepted, message)
Cancel = Callable[[], tuple[bool, str]]
# finish(final status) -> result fields known at the end (e.g. a measured displacement)
Finish = Callable[[Any], dict]


class TaskAction:
    """The action server of one task node (see the module docstring)."""

    def __init__(self, node, action_type: type, name: str, start: Start, cancel: Cancel,
                 finish: Finish | None = None) -> None:
        self._type = action_type
        self._start, self._cancel, self._finish = start, cancel, finish
        self._active: tuple | None = None     # (goal handle, task id, future of the end)
        self._server = ActionServer(
            node, action_type, name, execute_callback=self._execute,
            goal_callback=lambda goal: GoalResponse.ACCEPT,
            cancel_callback=self._on_cancel,
            callback_group=MutuallyExclusiveCallbackGroup())

    def _on_cancel(self, goal_handle) -> CancelResponse:
        if self._active is None or self._active[0] is not goal_handle:
            return CancelResponse.REJECT
        ok, _ = self._cancel()
        return CancelResponse.ACCEPT if ok else CancelResponse.REJECT

    async def _execute(self, goal_handle):
        result = self._type.Result()
        try:
            accepted, message, task_id, fields = self._start(goal_handle.request)
        except Exception as exc:  # noqa: BLE001 - no goal may end the node
            accepted, message, task_id, fields = False, f'refused: {exc!r}', '', {}
        for key, value in fields.items():
            setattr(result, key, value)
        result.task_id, result.message = task_id, message
        if not accepted:
            goal_handle.abort()
            return result
        done = Future()
        self._active = (goal_handle, task_id, done)
        try:
            status = await done
        finally:
            self._active = None
        result.success = status.state == SUCCEEDED
        result.message = status.message
        if self._finish is not None:
            for key, value in self._finish(status).items():
                setattr(result, key, value)
        if status.state == SUCCEEDED:
            goal_handle.succeed()
        elif status.state == CANCELED and goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def update(self, status) -> None:
        """A task status the node published: feedback to the goal that owns the task, and
        its end when the status is final (call from the node's status publisher)."""
        if self._active is None:
            return
        goal_handle, task_id, done = self._active
        if status.task_id != task_id or done.done():
            return
        feedback = self._type.Feedback(phase=status.phase, progress=float(status.progress),
                                       message=status.message)
        goal_handle.publish_feedback(feedback)
        if status.state in FINAL:
            done.set_result(status)

    def destroy(self) -> None:
        self._server.destroy()
