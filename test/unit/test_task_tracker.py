"""Shared task state machine: running, busy, success, failure, cancel."""

from hrp2_tasks.task_tracker import CANCELED, FAILED, RUNNING, SUCCEEDED, TaskTracker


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


def test_a_silent_controller_fails_the_task_after_the_timeout():
    t = TaskTracker('stepover')
    assert t.check_silence(100.0) is None                   # nothing runs
    t.start('s-1', 's-1', 'approach')
    t.heard(100.0)
    t.observe('s-1', 'approach', 0.1, 0.5)
    assert t.check_silence(104.0, timeout_s=5.0) is None
    t.heard(104.5)                                          # still talking
    assert t.check_silence(109.0, timeout_s=5.0) is None
    failed = t.check_silence(110.0, timeout_s=5.0)
    assert failed.state == FAILED and 'controller' in failed.message and not t.running
