"""Shared task state machine: running, busy, success, failure, cancel."""

import pytest
from hrp2_tasks.task_tracker import (
    CANCELED, CONTROLLER_SILENT_S, FAILED, RUNNING, SIM_SILENT_S, STALL_GRACE_S, SUCCEEDED,
    TaskTracker)


def test_success_after_the_controller_goes_idle():
    t = TaskTracker('pivot', status_period_s=0.1)
    assert not t.running
    t.start('pivot-1', 'p0', 'reach')
    assert t.running and 'busy' in t.busy_message()
    s = t.observe('p0', 'reach', 0.1, 1.0)
    assert s.state == RUNNING and s.phase == 'reach'
    assert t.observe('p0', 'reach', 0.11, 1.05) is None           # rate limited
    assert t.observe('p0', 'squeeze', 0.12, 1.06).phase == 'squeeze'   # phase change
    t.follow('p1')
    assert t.observe('p0', 'hold', 0.2, 1.2) is None              # old piece still running
    assert t.observe('p1', 'incline', 0.3, 1.3).state == RUNNING
    done = t.observe('', 'idle', 0.0, 2.0)
    assert done.state == SUCCEEDED and done.progress == 1.0 and not t.running


def test_abort_is_a_failure_and_cancel_ends_canceled():
    t = TaskTracker('stepover')
    t.start('s-1', 's-1', 'approach')
    t.observe('s-1', 'approach', 0.1, 0.5)
    assert t.observe('', 'holding', 0.0, 0.6).state == FAILED
    t.start('s-2', 's-2', 'approach')
    t.observe('s-2', 'approach', 0.1, 0.5)
    t.follow('s-2-cancel', canceling=True)
    t.observe('s-2-cancel', 'cancel', 0.0, 0.7)
    assert t.observe('', 'idle', 0.0, 3.0).state == CANCELED


def test_a_wind_down_after_a_failure_ends_failed_with_the_reason():
    t = TaskTracker('pivot')
    t.start('pivot-1', 'p0', 'reach')
    t.observe('p0', 'hold', 0.3, 1.0)
    t.follow('p-release', failure='next piece refused: box out of reach')
    assert t.observe('p-release', 'release', 0.9, 2.0).state == RUNNING
    done = t.observe('', 'idle', 0.0, 3.0)
    assert done.state == FAILED and 'out of reach' in done.message


def test_a_sim_reset_mid_task_is_a_failure_not_a_success():
    """After /sim/reset the controller restarts idle with the clock back at 0: that is not
    the plan finishing."""
    t = TaskTracker('stepover')
    t.start('s-1', 's-1', 'approach')
    t.observe('s-1', 'phase1_front_foot', 0.4, 12.0)
    done = t.observe('', 'idle', 0.0, 0.005)
    assert done.state == FAILED and 'reset' in done.message and not t.running
    t.start('s-2', 's-2', 'approach')                      # a new task starts clean
    assert t.observe('s-2', 'approach', 0.1, 0.5).state == RUNNING


def _checks(t, start, end, sim=False):
    """Run the silence check every 0.1 s from ``start`` to ``end`` (the node's timer),
    hearing the sim at each one when ``sim``; the first failure or None."""
    for k in range(int(round((end - start) / 0.1)) + 1):
        now = start + 0.1 * k
        if sim:
            t.heard_sim(now)
        failed = t.check_silence(now)
        if failed is not None:
            return now, failed
    return None


def test_a_silent_controller_fails_the_task_within_two_seconds():
    t = TaskTracker('stepover')
    assert t.check_silence(100.0) is None                   # nothing runs
    t.start('s-1', 's-1', 'approach')
    t.heard(100.0)
    t.observe('s-1', 'approach', 0.1, 0.5)
    assert _checks(t, 100.0, 101.0, sim=True) is None
    t.heard(101.0)                                          # still talking
    when, failed = _checks(t, 101.0, 105.0, sim=True)
    assert 101.0 + CONTROLLER_SILENT_S < when <= 101.0 + 2.0
    assert failed.state == FAILED and not t.running
    assert 'while the sim goes on: is rmc_controller running?' in failed.message


def test_the_sim_is_watched_only_once_heard():
    t = TaskTracker('stepover')
    t.start('s-1', 's-1', 'approach')
    t.heard(0.0)
    when, failed = _checks(t, 0.0, 3.0)            # no /clock subscription: the controller
    assert 'rmc_controller' in failed.message and when > CONTROLLER_SILENT_S


def test_a_silent_sim_is_named_as_the_cause():
    t = TaskTracker('pivot')
    t.start('p-1', 'p-1', 'stance')
    t.heard(10.0)
    t.heard_sim(10.0)
    when, failed = _checks(t, 10.0, 15.0)
    assert 10.0 + SIM_SILENT_S - 1e-9 < when <= 10.0 + SIM_SILENT_S + 0.15
    assert (f'no message from the sim for {when - 10.0:.1f} s: sim_bridge died or hangs'
            in failed.message)


def test_a_silent_sim_waiting_for_a_silent_controller_names_the_controller():
    """In lockstep a dead controller leaves the sim waiting (its held ticks come every 0.5 s,
    or later on a loaded machine): when no controller state answers the sim's last tick,
    the controller is named; when one does, the sim."""
    for answered, named in ((10.005, 'sim_bridge died or hangs'),
                            (10.0, 'is rmc_controller running?')):
        t = TaskTracker('stepover')
        t.start('s-1', 's-1', 'approach')
        t.heard(10.0)
        t.observe('s-1', 'approach', 0.1, answered)       # the newest state's stamp
        t.heard_sim(10.0, 10.005)                          # the sim's newest tick
        when, failed = _checks(t, 10.0, 15.0)
        assert when <= 10.0 + SIM_SILENT_S + 0.15, when    # the sim's limit, not 1.5 s
        assert named in failed.message, failed.message


def test_a_stall_of_this_process_is_not_taken_for_a_silent_controller():
    """The checks themselves stopped for 3 s (a long callback in the task node): the states
    queued meanwhile are not read yet, so the tracker starts counting again."""
    t = TaskTracker('stepover')
    t.start('s-1', 's-1', 'approach')
    t.heard(100.0)
    assert _checks(t, 100.0, 100.5, sim=True) is None
    assert t.check_silence(103.5) is None                   # the first check after the stall
    t.heard(103.6)                                          # the queued states arrive
    assert _checks(t, 103.6, 104.6, sim=True) is None
    assert t.running
    # a stall right when the controller died: the failure comes soon after the stall
    assert t.check_silence(107.0) is None                   # 2.4 s of silence, but stalled
    when, failed = _checks(t, 107.1, 110.0, sim=True)
    assert when == pytest.approx(107.0 + STALL_GRACE_S + 0.1), when
    assert 'while the sim goes on' in failed.message
