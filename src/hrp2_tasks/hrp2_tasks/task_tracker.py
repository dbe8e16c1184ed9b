"""Task state of a step-over or pivot as seen from the controller (ROS-free).

A task node starts a task when the controller accepts its plan, then feeds every
``/wbc/state`` it reads to :meth:`TaskTracker.observe`: while the controller runs one of the
task's plans the tracker reports RUNNING with the phase; when the controller is back to
``idle`` the task SUCCEEDED (or CANCELED after a cancel); ``holding`` means the controller
aborted the plan (FAILED). Busy checks, cancel bookkeeping and the status rate live here once.
"""

from __future__ import annotations

import dataclasses

PENDING, RUNNING, SUCCEEDED, FAILED, CANCELED = 0, 1, 2, 3, 4   # TaskStatus constants
RESET_TOLERANCE_S = 0.0025   # controller states older than the newest by more: a sim reset
STAMP_TOLERANCE_S = 1e-6     # a controller state with this stamp answers that tick
# Wall time without a controller state that fails a running task: the controller answers every
# tick (200 Hz of sim time; a lockstep sim waits at most 0.5 s for it), so 1.5 s of silence is a
# dead or hung controller or sim, and the FAILED status goes out within 2 s (issue #12)
CONTROLLER_SILENT_S = 1.5
# Wall time without a message from the sim that fails a running task: the sim publishes /clock
# every tick, at least every lockstep_timeout_s (0.5 s) when no command comes. At 1.0 s a
# loaded CI run once took a dead controller for a dead sim (a 1.1 s gap between the held
# ticks); below CONTROLLER_SILENT_S, so that a dead sim is not taken for a dead controller
SIM_SILENT_S = 1.3
# The silence check itself late by more than this: this process was stalled (a long callback),
# and what arrived meanwhile is not read yet; the check then waits STALL_GRACE_S more
CHECK_STALL_S = 0.5
STALL_GRACE_S = 0.3
STATE_NAMES = {PENDING: 'PENDING', RUNNING: 'RUNNING', SUCCEEDED: 'SUCCEEDED',
               FAILED: 'FAILED', CANCELED: 'CANCELED'}


@dataclasses.dataclass(frozen=True)
class Status:
    """One /task/status message's content."""

    task_id: str
    task: str
    state: int
    phase: str
    progress: float
    message: str = ''


class TaskTracker:
    """Follows one task at a time (see the module docstring).

    Args:
        task: 'stepover' or 'pivot'.
        status_period_s: RUNNING statuses at most this often (simulated time), and at every
            phase change.
    """

    def __init__(self, task: str, status_period_s: float = 0.1) -> None:
        self.task = task
        self.status_period_s = status_period_s
        self.task_id = ''
        self.plan_id = ''          # the controller plan currently carrying the task
        self.state = PENDING
        self.phase = ''
        self.progress = 0.0
        self.canceling = False
        self.failure = ''          # set when the task winds down after a failure
        self._last_status = -1.0
        self._last_stamp = -1.0    # newest controller state seen while running [s]
        self._heard_wall = None    # wall time [s] of the last controller state (any)
        self._sim_heard_wall = None   # ... of the last message from the sim (/clock)
        self._sim_time = -1.0         # the simulated time of its newest /clock [s]
        self._checked_wall = None     # ... of the last silence check

    @property
    def running(self) -> bool:
        """Whether a task is running (new requests are refused as busy)."""
        return self.state == RUNNING

    def busy_message(self) -> str:
        """Why a new request is refused while a task runs."""
        return (f'busy: task {self.task_id!r} is running (phase {self.phase!r}); wait for it '
                f'or cancel it')

    def start(self, task_id: str, plan_id: str, phase: str, message: str = '') -> Status:
        """The controller accepted the task's first plan."""
        self.task_id, self.plan_id, self.state = task_id, plan_id, RUNNING
        self.phase, self.progress, self.canceling, self._last_status = '', 0.0, False, -1.0
        self.failure, self._last_stamp, self._heard_wall = '', -1.0, None
        return Status(task_id, self.task, RUNNING, phase, 0.0, message)

    def follow(self, plan_id: str, canceling: bool = False, failure: str = '') -> None:
        """The task continues with another controller plan (next piece, cancel plan, or a
        safe wind-down after ``failure``: the task then ends FAILED with that reason)."""
        self.plan_id = plan_id
        self.canceling = self.canceling or canceling
        self.failure = self.failure or failure

    def finish(self, state: int, message: str) -> Status:
        """End the task in ``state`` (SUCCEEDED, FAILED or CANCELED)."""
        self.state = state
        progress = 1.0 if state == SUCCEEDED else self.progress
        return Status(self.task_id, self.task, state, self.phase, progress, message)

    def heard(self, wall_s: float) -> None:
        """A controller state arrived at wall time ``wall_s`` (decoded or not)."""
        self._heard_wall = wall_s

    def heard_sim(self, wall_s: float, sim_time_s: float | None = None) -> None:
        """A message from the sim (its ``/clock``: ``sim_time_s``) arrived at wall time
        ``wall_s``."""
        self._sim_heard_wall = wall_s
        if sim_time_s is not None:
            self._sim_time = sim_time_s

    def check_silence(self, wall_s: float, timeout_s: float = CONTROLLER_SILENT_S,
                      sim_timeout_s: float = SIM_SILENT_S) -> Status | None:
        """FAILED when a task runs and the sim has been silent for ``sim_timeout_s`` (it died
        or hangs) or the controller for ``timeout_s`` of wall time while the sim goes on:
        the task does not stay "running" for ever. Call it every 0.1 s or so.

        The sim is watched only once :meth:`heard_sim` was called."""
        stalled = self._checked_wall is not None and wall_s - self._checked_wall > CHECK_STALL_S
        self._checked_wall = wall_s
        if not self.running:
            return None
        if self._heard_wall is None:
            self._heard_wall = wall_s
        if stalled:       # at the earliest STALL_GRACE_S from now, once the queue is read
            self._heard_wall = max(self._heard_wall, wall_s - timeout_s + STALL_GRACE_S)
            if self._sim_heard_wall is not None:
                self._sim_heard_wall = max(self._sim_heard_wall,
                                           wall_s - sim_timeout_s + STALL_GRACE_S)
        silent = wall_s - self._heard_wall
        if self._sim_heard_wall is not None and wall_s - self._sim_heard_wall > sim_timeout_s:
            if self._last_stamp < self._sim_time - STAMP_TOLERANCE_S:
                # no state answers the sim's last tick: the controller stopped first, and
                # the sim (lockstep) waits for it; its held ticks were late (once 1.3 s on a
                # loaded machine, which named the sim)
                return self.finish(FAILED, f'no state from the controller for {silent:.1f} s '
                                           f'(none answers the sim\'s tick at '
                                           f'{self._sim_time:.3f} s, and the sim waits for it): '
                                           f'is rmc_controller running? The task was dropped')
            return self.finish(FAILED, f'no message from the sim for '
                                       f'{wall_s - self._sim_heard_wall:.1f} s: sim_bridge died '
                                       f'or hangs; the task was dropped')
        if silent > timeout_s:
            return self.finish(FAILED, f'no state from the controller for {silent:.1f} s while '
                                       f'the sim goes on: is rmc_controller running? The task '
                                       f'was dropped')
        return None

    def observe(self, controller_plan: str, controller_phase: str, progress: float,
                stamp_s: float) -> Status | None:
        """Feed one controller state; returns a status to publish, or None.

        Args:
            controller_plan: the controller's running plan id ('' when idle or holding).
            controller_phase: its phase ('idle', 'holding' or the plan's phase name).
            progress: task progress [0..1] to report.
            stamp_s: the state's time stamp [s].
        """
        if not self.running:
            return None
        if stamp_s < self._last_stamp - RESET_TOLERANCE_S:
            return self.finish(FAILED, f'the sim was reset (its clock went back from '
                                       f'{self._last_stamp:.2f} s to {stamp_s:.2f} s); the '
                                       f'controller dropped the task\'s plan')
        self._last_stamp = max(self._last_stamp, stamp_s)
        if controller_plan != self.plan_id:
            if controller_phase == 'holding':
                return self.finish(FAILED, 'the controller aborted the plan')
            if controller_phase == 'idle' and self.phase:
                if self.failure:
                    return self.finish(FAILED, self.failure)
                if self.canceling:
                    return self.finish(CANCELED, 'canceled: balanced stance')
                return self.finish(SUCCEEDED, f'{self.task} finished')
            return None
        changed = controller_phase != self.phase
        self.phase, self.progress = controller_phase, float(progress)
        if changed or stamp_s - self._last_status >= self.status_period_s:
            self._last_status = stamp_s
            return Status(self.task_id, self.task, RUNNING, controller_phase, self.progress)
        return None
