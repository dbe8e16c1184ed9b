"""How a task script's run ends (scripts/run_dirs.py): Ctrl-C is exit status 130 however it
surfaces, and any other failure is not taken for one."""

import os
import signal

import pytest

from run_dirs import exit_status


def _interrupted_inside_a_native_call():
    os.kill(os.getpid(), signal.SIGINT)      # the handler raises KeyboardInterrupt here...
    raise AssertionError('not reached')


def test_ctrl_c_is_130(capsys):
    assert exit_status(_interrupted_inside_a_native_call, 'task') == 130
    assert 'task: interrupted' in capsys.readouterr().err


def test_ctrl_c_that_surfaces_as_another_exception_is_130():
    def main():
        try:
            _interrupted_inside_a_native_call()
        except KeyboardInterrupt:
            # ...which pybind11 turns into this when the signal lands in rclpy's C++ layer
            raise RuntimeError('Unable to convert call argument') from None
    assert exit_status(main, 'task') == 130


def test_a_failure_without_ctrl_c_is_raised():
    def main():
        raise RuntimeError('Unable to convert call argument')
    with pytest.raises(RuntimeError):
        exit_status(main, 'task')
    assert exit_status(lambda: 3, 'task') == 3


def test_ctrl_c_while_rclpy_spins_is_delivered_after_the_spin():
    """Inside SigintAtSafePoints (around every spin_once of GraphClient) the signal does not
    interrupt the code in between (rclpy's, where it once left a half-built Task); it reaches
    the script's handler, once, when the block ends."""
    from hrp2_bringup.graph import SigintAtSafePoints
    reached = []

    def main():
        with SigintAtSafePoints() as sigint:
            os.kill(os.getpid(), signal.SIGINT)
            reached.append(sigint.caught)             # not interrupted: still running here
        reached.append('after')                       # not reached: delivered on exit
        return 0
    assert exit_status(main, 'task') == 130
    assert reached == [True]


def test_no_ctrl_c_leaves_the_handler_as_it_was():
    from hrp2_bringup.graph import SigintAtSafePoints
    handler = signal.getsignal(signal.SIGINT)
    with SigintAtSafePoints() as sigint:
        pass
    assert not sigint.caught
    assert signal.getsignal(signal.SIGINT) is handler


@pytest.fixture(autouse=True)
def _restore_sigint():
    previous = signal.getsignal(signal.SIGINT)
    yield
    signal.signal(signal.SIGINT, previous)
