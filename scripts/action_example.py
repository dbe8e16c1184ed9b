#!/usr/bin/env python3
"""Example action client: a step-over (or a pivot) as a ROS 2 action on a running graph.

  scripts/hrp2.py up --scenario stepover          # in another terminal
  scripts/action_example.py stepover              # the box in the scene
  scripts/action_example.py stepover --cancel-after 10
  scripts/action_example.py pivot                 # after `hrp2.py reset --scenario pivot`

Sends one goal to /stepover (hrp2_interfaces/action/StepOver, all-zero obstacle: the box
in the scene) or /pivot (hrp2_interfaces/action/Pivot, the paper's values), prints every
feedback (phase, progress) and the result; --cancel-after S cancels the goal through the
action protocol S seconds (wall) after it was accepted. Finds the graph as hrp2.py does
(--domain N, or the one `hrp2.py up` started, or ROS_DOMAIN_ID). Exit status 0 when the
goal succeeded (or was canceled as asked), 1 otherwise.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('task', choices=('stepover', 'pivot'))
    parser.add_argument('--cancel-after', type=float, metavar='S',
                        help='cancel the goal this many seconds after it was accepted')
    parser.add_argument('--domain', type=int, help='ROS_DOMAIN_ID of the graph')
    args = parser.parse_args(argv)
    if args.cancel_after is not None and not (math.isfinite(args.cancel_after)
                                              and args.cancel_after >= 0):
        print('action_example: --cancel-after must be a number >= 0', file=sys.stderr)
        return 2
    project_env.ensure()
    from action_msgs.msg import GoalStatus
    from hrp2_interfaces.action import Pivot, StepOver
    from rclpy.action import ActionClient

    from hrp2 import find_domain
    from hrp2_bringup.graph import GraphClient

    domain, source = find_domain(args)
    if domain is None:
        print(f'action_example: {source}', file=sys.stderr)
        return 1
    client = GraphClient(domain)
    try:
        kind, name = (StepOver, '/stepover') if args.task == 'stepover' else (Pivot, '/pivot')
        action = ActionClient(client.node, kind, name)
        if not action.wait_for_server(timeout_sec=30.0):
            print(f'action_example: no {name} action server on ROS_DOMAIN_ID {domain}',
                  file=sys.stderr)
            return 1
        last = {'phase': None, 'tenth': -1}

        def on_feedback(message):      # the phase changes and every 10 % (it comes at 10 Hz)
            f = message.feedback
            tenth = int(10 * f.progress)
            if f.phase != last['phase'] or tenth != last['tenth']:
                print(f'feedback: {f.phase:18s} {100 * f.progress:5.1f} %', flush=True)
                last.update(phase=f.phase, tenth=tenth)
        sent = action.send_goal_async(kind.Goal(), feedback_callback=on_feedback)
        client.wait_future(sent, 60.0)
        handle = sent.result()
        if handle is None or not handle.accepted:
            print('action_example: goal not accepted', file=sys.stderr)
            return 1
        print(f'goal accepted by {name}', flush=True)
        result = handle.get_result_async()
        accepted_at = time.monotonic()
        canceled = False
        while not result.done():
            client.executor.spin_once(timeout_sec=0.1)
            if (args.cancel_after is not None and not canceled
                    and time.monotonic() - accepted_at >= args.cancel_after):
                handle.cancel_goal_async()
                canceled = True
                print('canceling through the action protocol', flush=True)
        outcome = result.result()
        status = {GoalStatus.STATUS_SUCCEEDED: 'SUCCEEDED', GoalStatus.STATUS_CANCELED:
                  'CANCELED', GoalStatus.STATUS_ABORTED: 'ABORTED'}.get(outcome.status,
                                                                        str(outcome.status))
        fields = ', '.join(f'{name} {_shown(getattr(outcome.result, name))}'
                           for name in outcome.result.get_fields_and_field_types()
                           if name not in ('message', 'success'))
        print(f'result: {status}: {outcome.result.message}\n  {fields}')
        wanted = GoalStatus.STATUS_CANCELED if canceled else GoalStatus.STATUS_SUCCEEDED
        return 0 if outcome.status == wanted else 1
    finally:
        client.close()


def _shown(value) -> str:
    """A result field in words: numbers rounded, a displacement as x/y/theta."""
    if isinstance(value, float):
        return f'{value:.4g}'
    if hasattr(value, 'theta'):
        return f'(x {value.x:.4f} m, y {value.y:.4f} m, theta {value.theta:.4f} rad)'
    return repr(value) if isinstance(value, str) else str(value)


if __name__ == '__main__':
    sys.exit(main())
