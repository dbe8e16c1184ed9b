#!/usr/bin/env python3
"""Pivot the paper's box in simulation: the whole graph as separate processes, one request.

Starts sim_bridge (scenario pivot: the 0.35 x 0.20 x 1.20 m, 3 kg box on the floor in front
of the robot, held by friction only), rmc_controller, pivot_manager and the recorder; calls
/pivot/request; follows /task/status; stops the graph; then reads the bag back and writes
into --out: report.json (DESIGN §8 pivot fields: object_displacement_m measured from the
simulated box pose, the rigid prediction, grasp force statistics from the sim's wrist
sensors, CoM margin from the recorded state, balancing-point error, steps taken),
bag/bag_0.mcap and the figures pivot_footprints.png (box from above, cf. paper Fig. 5),
pivot_grasp_forces.png and pivot_balance.png. The rotation alternates: -R at the near-right
vertex, +R at the near-left one. Exit code 0 only when the pivot succeeded (task SUCCEEDED,
no fall, box standing, both hands held it); 1 when it failed or was refused; 2 for bad
arguments or a used --out.

Example:  scripts/pivot.py --sequences 2 --rotation-deg 15
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402
from run_dirs import exit_status, run_dir  # noqa: E402
from task_requests import (  # noqa: E402
    note_recorder_exit, record_after_refusal, request_past_startup, wait_in_the_loop)

MIN_HELD_FORCE_N = 1.0     # a hand whose 20-sample mean force falls below this while the box
                           # is held has lost contact: it let go [N]
MAX_BOX_TILT_DEG = 15.0    # beyond this the box has tipped over [deg]


def parse_args(argv=None) -> argparse.Namespace:
    """Command line (see the module docstring); zeros mean the paper's values."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--sequences', type=int, default=2, help='pivot sequences (paper: 2)')
    parser.add_argument('--rotation-deg', type=float, default=15.0,
                        help='|phi| per sequence [deg] (paper: 15)')
    parser.add_argument('--inclination-deg', type=float, default=5.0,
                        help='theta [deg] (paper: 5)')
    parser.add_argument('--axis-deg', type=float, default=18.4,
                        help='angle of the axis a to the side edge [deg] (paper: 18.4)')
    parser.add_argument('--grasp-force', type=float, default=25.0,
                        help='f_xd of eq. (4) [N] (paper: 25)')
    parser.add_argument('--step-trigger', type=float, default=0.05,
                        help='D: step when the box moved this far [m] (paper: 0.05)')
    parser.add_argument('--start-time', type=float, default=15.0,
                        help='simulated time [s] at which the robot starts; the plan is made '
                             'from the robot and the box as they are 3 s before, so that a '
                             'run does not depend on when the request came; 0: as soon as '
                             'planned (default 15.0: the request came 0.1-7.4 s into the run)')
    parser.add_argument('--no-balancing-point', action='store_true',
                        help='controller without the static balancing point (for comparison)')
    parser.add_argument('--no-sideways-compliance', action='store_true',
                        help='palms without the common sideways yield to an unequal squeeze '
                             '(only the paper\'s grip impedance; for comparison)')
    parser.add_argument('--out', default=None,
                        help='output directory (default runs/<timestamp>-pivot/)')
    parser.add_argument('--timeout', type=float, default=900.0,
                        help='wall-clock limit for the whole run [s]')
    return parser.parse_args(argv)


def check_args(args) -> str:
    """A message for the first bad argument, '' when all are usable (ranges: the node)."""
    for name in ('rotation_deg', 'inclination_deg', 'axis_deg', 'grasp_force', 'step_trigger',
                 'timeout'):
        value = getattr(args, name)
        if not math.isfinite(value) or value <= 0.0:
            return f'--{name.replace("_", "-")} must be a positive number, got {value}'
    if not math.isfinite(args.start_time) or args.start_time < 0.0:
        return f'--start-time must be 0 or a positive number of seconds, got {args.start_time}'
    if args.sequences < 1:
        return f'--sequences must be at least 1, got {args.sequences}'
    return ''


def analyse(bag_path: str, report: dict, out: Path) -> None:
    """Measured numbers and figures from the bag into ``report``."""
    from pivot_manager.report import figures, measure, read_bag
    bag = read_bag(bag_path)
    report.update(measure(bag))
    report['figures'] = figures(bag, out)


def main(argv=None) -> int:
    """Run one pivot; see the module docstring."""
    args = parse_args(argv)
    problem = check_args(args)
    if problem:
        print(f'pivot: {problem}', file=sys.stderr)
        return 2
    out, problem = run_dir(args.out, 'pivot')
    if problem:
        print(f'pivot: {problem}', file=sys.stderr)
        return 2
    project_env.ensure()
    from hrp2_interfaces.msg import SimStatus, TaskStatus
    from hrp2_interfaces.srv import RequestPivot
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hrp2_bringup.graph import Graph, NodeSpec
    from hrp2_tasks.stamps import header_seconds

    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.monotonic()
    request = {'sequences': args.sequences, 'rotation_deg': args.rotation_deg,
               'inclination_deg': args.inclination_deg, 'axis_deg': args.axis_deg,
               'grasp_force': args.grasp_force, 'step_trigger_m': args.step_trigger,
               'start_time_s': args.start_time,
               'static_balancing': not args.no_balancing_point,
               'sideways_compliance': not args.no_sideways_compliance}
    report = {'task': 'pivot', 'success': False, 'reason': '', 'request': request,
              'feasible': False, 'planned': False, 'collisions': 0, 'min_clearance_m': None,
              'fell': False, 'max_com_outside_support_m': 0.0, 'lockstep_misses': 0,
              'sim_duration_s': 0.0, 'wall_s': 0.0, 'mcap': ''}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with Graph(out / 'logs') as graph:
        print(f'pivot: starting the graph (ROS_DOMAIN_ID {graph.domain_id})', flush=True)
        graph.start(NodeSpec('hrp2_bringup', 'recorder', use_sim_time=False,
                             parameters={'output_dir': str(out / 'bag')}))
        # the recorder first (it is up before anything publishes), the task nodes at once
        graph.start_all([
            NodeSpec('rmc_controller', 'rmc_controller', use_sim_time=False, parameters={
                'static_balancing': not args.no_balancing_point,
                'sideways_compliance': not args.no_sideways_compliance,
                'command_subscribers': 2},  # the sim and the recorder: every command is in the bag
                wait_for_services=('/wbc/execute',)),
            NodeSpec('pivot_manager', 'pivot_manager', wait_for_services=('/pivot/request',))])
        # the sim last: simulated time starts when the task nodes can answer (started with
        # them, the lockstep graph ran 6.5 s of simulated time before the pivot manager was
        # up, and slowed its start-up)
        graph.start(NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={
            'scenario': 'pivot', 'recorder_node': 'recorder'},  # every state from t = 0
            wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',)))
        state = {'status': None, 'sim': None, 'last_print': 0.0, 'phase': ''}

        def on_status(msg):
            state['status'] = msg
            if 'first_status_s' not in state and header_seconds(msg) >= args.start_time - 1e-6:
                # the execution's start: the robot stands until --start-time
                state['first_status_s'], state['first_status_wall'] = (header_seconds(msg),
                                                                      time.monotonic())
            if msg.phase != state['phase']:
                state['phase'] = msg.phase
                print(f'pivot: {header_seconds(msg):7.2f} s  {msg.phase:9s} '
                      f'{100 * msg.progress:5.1f} %', flush=True)

        graph.node.create_subscription(TaskStatus, '/task/status', on_status, qos)
        graph.node.create_subscription(SimStatus, '/sim/status',
                                       lambda m: state.__setitem__('sim', m), qos)
        problem = wait_in_the_loop(graph, lambda: state['sim'])
        if problem:
            print(f'pivot: {problem} (the request will say more)', file=sys.stderr)
        print(f'pivot: graph up in {time.monotonic() - wall0:.1f} s; requesting '
              f'{args.sequences} sequences of {args.rotation_deg:g} deg (planning the whole '
              f'task takes a few seconds)', flush=True)
        deg = math.radians
        req = RequestPivot.Request(
            sequences=args.sequences, rotation_angle=deg(args.rotation_deg),
            inclination_angle=deg(args.inclination_deg), axis_angle=deg(args.axis_deg),
            step_trigger_distance=args.step_trigger, grasp_force=args.grasp_force,
            start_time=args.start_time)
        response = request_past_startup(
            graph, lambda: graph.call(RequestPivot, '/pivot/request', req, timeout_s=120))
        print(f'pivot: {"accepted" if response.accepted else "refused"}: {response.message}',
              flush=True)
        report['manager_message'] = response.message
        report['planned'] = report['feasible'] = bool(response.accepted)
        report['planned_duration_s'] = response.duration
        if not response.accepted:
            report['reason'] = f'refused: {response.message}'
            record_after_refusal(graph, lambda: state['sim'])
        else:
            finished = graph.spin_until(
                lambda: state['status'] is not None and state['status'].state in (
                    TaskStatus.SUCCEEDED, TaskStatus.FAILED, TaskStatus.CANCELED),
                timeout_s=args.timeout)
            if finished and 'first_status_s' in state:
                # execution only (no start-up, no bag analysis): wall / simulated seconds
                span = header_seconds(state['status']) - state['first_status_s']
                report['execution_sim_s'] = span
                report['execution_end_s'] = header_seconds(state['status'])
                report['execution_wall_per_sim'] = (
                    time.monotonic() - state['first_status_wall']) / span if span > 0 else None
            graph.spin_until(lambda: False, timeout_s=1.0)  # last messages
            s = state['status']
            if not finished:
                report['reason'] = f'timed out after {args.timeout:.0f} s'
            elif s.state != TaskStatus.SUCCEEDED:
                report['reason'] = f'task ended in state {s.state}: {s.message}'
        if state['sim'] is not None:
            report['lockstep_misses'] = int(state['sim'].lockstep_misses)
    note_recorder_exit(graph, report, 'pivot')
    bags = sorted((out / 'bag').glob('*.mcap'))
    report['mcap'] = str(bags[0]) if bags else ''
    if report['mcap'] and report['planned']:
        print('pivot: measuring from the bag and drawing figures', flush=True)
        try:
            analyse(report['mcap'], report, out)
        except Exception as exc:  # noqa: BLE001 - a broken analysis must not lose the report
            report['analysis_error'] = f'{type(exc).__name__}: {exc}'
            print(f'pivot: bag analysis failed: {report["analysis_error"]}', file=sys.stderr)
    report['wall_s'] = time.monotonic() - wall0
    if report['planned'] and not report['reason']:
        problems = []
        if report['fell']:
            problems.append('the robot fell')
        if report['max_com_outside_support_m'] > 0.0:
            problems.append(f'CoM {report["max_com_outside_support_m"] * 1000:.0f} mm outside '
                            f'the support polygon')
        if (report.get('object_max_tilt_deg') or 0.0) > MAX_BOX_TILT_DEG:
            problems.append(f'the box tipped ({report["object_max_tilt_deg"]:.0f} deg)')
        if report.get('grasp_force_min_n') is None or \
                report['grasp_force_min_n'] < MIN_HELD_FORCE_N:
            problems.append(f'a hand let go of the box (min grip force '
                            f'{report.get("grasp_force_min_n")} N)')
        if not report['mcap']:
            problems.append('no bag was recorded')
        report['success'] = not problems
        report['reason'] = '; '.join(problems) or 'pivoted'
    (out / 'report.json').write_text(json.dumps(report, indent=2, default=float) + '\n')
    d = report.get('object_displacement_m') or {}
    p = report.get('predicted_displacement_m') or {}
    print(f'pivot: {"SUCCESS" if report["success"] else "FAILED"}: {report["reason"]}; box moved '
          f'x {d.get("x", float("nan")) * 1000:.0f} mm (rigid prediction '
          f'{p.get("x", float("nan")) * 1000:.0f}), grip mean '
          f'{report.get("grasp_force_mean_n") or float("nan"):.1f} N; report '
          f'{out / "report.json"}', flush=True)
    return 0 if report['success'] else 1


if __name__ == '__main__':
    sys.exit(exit_status(main, 'pivot'))
