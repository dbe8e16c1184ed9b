"""What the task scripts (``stepover.py``, ``pivot.py``) do around their one request: wait
until the graph is in the loop, send the request again while it is refused only because the
graph is still starting, and record a second more after a refusal (the bag then shows that
nothing moved). ROS modules are imported when called: the scripts set up the environment
first (``project_env``)."""

from __future__ import annotations

import sys
from typing import Any, Callable

# refusals that only say a node has not heard its first message yet (right after start-up)
STARTUP_REFUSALS = ('received yet', 'none is perceived', 'no box is perceived')
REQUEST_ATTEMPTS = 20
RETRY_PAUSE_S = 0.5


def wait_in_the_loop(graph, sim_status: Callable[[], Any], timeout_s: float = 60.0) -> str:
    """Wait until the sim steps (with a ``recorder_node`` it first waits for the recorder's
    subscriptions) and the controller answers it (``/wbc/state`` flows); '' when it does,
    else what is missing."""
    from hrp2_interfaces.msg import WbcState
    if not graph.spin_until(lambda: sim_status() is not None and sim_status().steps > 0,
                            timeout_s=timeout_s):
        return f'the sim did not step within {timeout_s:.0f} s'
    if not graph.wait_for_message(WbcState, '/wbc/state', timeout_s=timeout_s):
        return f'the controller did not come into the loop within {timeout_s:.0f} s'
    return ''


def request_past_startup(graph, call: Callable[[], Any]) -> Any:
    """``call()`` until its response is accepted or refused for another reason than a
    start-up one (at most :data:`REQUEST_ATTEMPTS` times); the last response."""
    for _ in range(REQUEST_ATTEMPTS):
        response = call()
        if response.accepted or not any(p in response.message for p in STARTUP_REFUSALS):
            break
        graph.spin_until(lambda: False, timeout_s=RETRY_PAUSE_S)
    return response


def record_after_refusal(graph, sim_status: Callable[[], Any], seconds: float = 1.0) -> None:
    """Spin until the sim's clock is ``seconds`` past now: the robot standing after a
    refusal goes into the bag."""
    from hrp2_tasks.stamps import header_seconds
    now = sim_status()
    start = header_seconds(now) if now is not None else 0.0
    graph.spin_until(lambda: sim_status() is not None
                     and header_seconds(sim_status()) >= start + seconds, timeout_s=30)


def note_recorder_exit(graph, report: dict, script: str) -> None:
    """``report['recorder_exit_code']`` from the stopped graph, and a warning when the
    recorder did not end by itself: a bag cut short lacks its summary, and readers that
    seek it (the mcap library's indexed reader, ``replay.py``) refuse it."""
    code = graph.exit_codes.get('recorder')
    report['recorder_exit_code'] = code
    if code != 0:
        print(f'{script}: warning: the recorder exited with {code}; the bag may be '
              f'incomplete (its log: {graph.log_dir / "recorder.log"})', file=sys.stderr,
              flush=True)
