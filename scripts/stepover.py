#!/usr/bin/env python3
"""Step over a box in simulation: the whole graph as separate processes, one request.

Starts sim_bridge (scenario stepover, with the box), feasibility_server, stepover_planner,
rmc_controller and the recorder; calls /stepover/request; follows /task/status with progress
output; stops the graph; then reads the bag back and writes into --out: report.json (DESIGN
§8; min_clearance_m measured by putting every recorded state into MuJoCo), bag/bag_0.mcap,
fig6_foot_paths.png and fig7_components.png (like the paper's Figs. 6 and 7) and
com_support.png. Exit code 0 only when the step-over succeeded (no robot–obstacle contact,
no leg touching the other, no fall, both heels beyond the box, CoM inside the support
polygon throughout); 1 when it failed or was refused; 2 for bad arguments or a used --out.

Example:  scripts/stepover.py --depth 0.05 --height 0.15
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


def parse_args(argv=None) -> argparse.Namespace:
    """Command line (see the module docstring)."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--depth', type=float, default=0.05, help='box depth (x) [m]')
    parser.add_argument('--height', type=float, default=0.15, help='box height [m]')
    parser.add_argument('--width', type=float, default=0.60, help='box width (y) [m]')
    parser.add_argument('--distance', type=float, default=0.375,
                        help='x of the box near face; the robot stands at x = 0 [m]')
    parser.add_argument('--out', default=None,
                        help='output directory (default runs/<timestamp>-stepover/)')
    parser.add_argument('--timeout', type=float, default=900.0,
                        help='wall-clock limit for the whole run [s]')
    return parser.parse_args(argv)


def main(argv=None) -> int:
    """Run one step-over; see the module docstring."""
    args = parse_args(argv)
    for name in ('depth', 'height', 'width', 'distance'):
        value = getattr(args, name)
        if not math.isfinite(value) or (name != 'distance' and value <= 0.0):
            print(f'stepover: --{name} must be a positive number, got {value}', file=sys.stderr)
            return 2
    project_env.ensure()
    from hrp2_interfaces.msg import TaskStatus
    from hrp2_interfaces.msg import Obstacle as ObstacleMsg
    from hrp2_interfaces.msg import SimStatus
    from hrp2_interfaces.srv import CheckFeasibility, RequestStepOver
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from hrp2_bringup.graph import Graph, NodeSpec
    from hrp2_tasks.stamps import header_seconds

    out, problem = run_dir(args.out, 'stepover')
    if problem:
        print(f'stepover: {problem}', file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    centre_x = args.distance + args.depth / 2.0
    wall0 = time.monotonic()
    report = {'task': 'stepover', 'success': False, 'reason': '',
              'request': {'depth': args.depth, 'height': args.height, 'width': args.width,
                          'near_face_x': args.distance},
              'feasible': False, 'planned': False, 'collisions': 0, 'min_clearance_m': None,
              'fell': False,
              'max_com_outside_support_m': 0.0, 'min_com_margin_m': None,
              'lockstep_misses': 0, 'sim_duration_s': 0.0, 'wall_s': 0.0, 'mcap': ''}
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with Graph(out / 'logs') as graph:
        print(f'stepover: starting the graph (ROS_DOMAIN_ID {graph.domain_id})', flush=True)
        graph.start(NodeSpec('hrp2_bringup', 'recorder', use_sim_time=False,
                             parameters={'output_dir': str(out / 'bag')}))
        # the recorder first (it is up before anything publishes), the task nodes at once
        graph.start_all([
            # no simulated time for the feasibility server: it never reads a clock, and
            # every use_sim_time node decodes /clock at 200 Hz
            NodeSpec('feasibility_service', 'feasibility_server', use_sim_time=False,
                     wait_for_services=('/feasibility/check',)),
            NodeSpec('rmc_controller', 'rmc_controller', use_sim_time=False, parameters={
                'command_subscribers': 2},  # the sim and the recorder: every command is in the bag
                wait_for_services=('/wbc/execute',)),
            NodeSpec('stepover_planner', 'stepover_planner',
                     wait_for_services=('/stepover/request',))])
        # the sim last: simulated time starts when the task nodes can answer (see pivot.py)
        graph.start(NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={
            'scenario': 'stepover', 'obstacle_depth': args.depth,
            'obstacle_height': args.height, 'obstacle_width': args.width,
            'obstacle_x': centre_x,
            'recorder_node': 'recorder'},  # the bag holds every state from t = 0
            wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',)))
        # only the low-rate topics live (the 200 Hz ones cost the lockstep graph ~8 % of its
        # speed here); everything else comes from the bag afterwards
        state = {'status': None, 'sim': None, 'last_print': 0.0, 'first_status_s': None}

        def on_status(msg):
            state['status'] = msg
            if state['first_status_s'] is None:
                state['first_status_s'] = header_seconds(msg)

        def on_sim(msg):
            state['sim'] = msg
        node = graph.node
        node.create_subscription(TaskStatus, '/task/status', on_status, qos)
        node.create_subscription(SimStatus, '/sim/status', on_sim, qos)
        problem = wait_in_the_loop(graph, lambda: state['sim'])
        if problem:
            print(f'stepover: {problem} (the request will say more)', file=sys.stderr)
        print(f'stepover: requesting {args.depth * 1000:.0f} x {args.height * 1000:.0f} mm box '
              f'at x = {args.distance:.3f} m', flush=True)
        obstacle = ObstacleMsg(depth=args.depth, height=args.height, width=args.width)
        obstacle.header.frame_id = 'world'
        obstacle.pose.position.x = centre_x
        obstacle.pose.orientation.w = 1.0
        response = request_past_startup(graph, lambda: graph.call(
            RequestStepOver, '/stepover/request', RequestStepOver.Request(obstacle=obstacle),
            timeout_s=120))
        print(f'stepover: {"accepted" if response.accepted else "refused"}: '
              f'{response.message}', flush=True)
        report['planner_message'] = response.message
        report['step_length_m'] = response.step_length
        report['obstacle_distance_m'] = response.obstacle_distance
        report['planned_min_clearance_m'] = response.min_clearance
        report['planned_duration_s'] = response.duration
        # what the database says (feasible) and whether the planner found a plan (planned)
        check = graph.call(CheckFeasibility, '/feasibility/check', CheckFeasibility.Request(
            depth=args.depth, height=args.height), timeout_s=30)
        report['feasible'] = bool(check.feasible)
        report['database'] = {'max_height_for_depth_m': check.max_height_for_depth,
                              'max_depth_for_height_m': check.max_depth_for_height}
        report['planned'] = bool(response.accepted)
        if not response.accepted:
            report['reason'] = f'refused: {response.message}'
            record_after_refusal(graph, lambda: state['sim'])
        else:
            accepted_wall = time.monotonic()

            def done():
                s = state['status']
                now = time.monotonic()
                if now - state['last_print'] > 5.0 and s is not None:
                    state['last_print'] = now
                    print(f'stepover: {s.phase:18s} {100 * s.progress:5.1f} %', flush=True)
                return s is not None and s.state in (TaskStatus.SUCCEEDED, TaskStatus.FAILED,
                                                     TaskStatus.CANCELED)
            finished = graph.spin_until(done, timeout_s=args.timeout)
            sim_span = (header_seconds(state['status']) - state['first_status_s']
                        if state['status'] is not None else 0.0)
            if finished and sim_span > 0:
                report['execution_sim_s'] = sim_span
                report['execution_wall_per_sim'] = (time.monotonic() - accepted_wall) / sim_span
            graph.spin_until(lambda: False, timeout_s=1.0)  # last messages
            s = state['status']
            if not finished:
                report['reason'] = f'timed out after {args.timeout:.0f} s'
            elif s.state != TaskStatus.SUCCEEDED:
                report['reason'] = f'task ended in state {s.state}: {s.message}'
        sim = state['sim']
        if sim is not None:
            report['lockstep_misses'] = int(sim.lockstep_misses)
    note_recorder_exit(graph, report, 'stepover')
    bags = sorted((out / 'bag').glob('*.mcap'))
    report['mcap'] = str(bags[0]) if bags else ''
    feet_beyond = None
    if report['mcap']:
        from stepover_planner.report import figures, measure, read_bag
        print('stepover: measuring from the bag and drawing figures', flush=True)
        try:
            bag = read_bag(report['mcap'])
            report.update(measure(bag))
            report['figures'] = figures(bag, out)
            heels = report.get('final_heel_x_m')
            far_x = centre_x + args.depth / 2.0
            feet_beyond = bool(heels) and all(h > far_x for h in heels.values())
        except Exception as exc:  # noqa: BLE001 - a broken analysis must not lose the report
            report['analysis_error'] = f'{type(exc).__name__}: {exc}'
            print(f'stepover: bag analysis failed: {report["analysis_error"]}', file=sys.stderr)
    report['wall_s'] = time.monotonic() - wall0
    if report['planned'] and not report['reason']:
        problems = []
        if report['collisions']:
            problems.append(f'{report["collisions"]} robot-obstacle contacts')
        if report.get('leg_contacts'):
            problems.append(f'{report["leg_contacts"]} contacts of one leg with the other')
        if report['fell']:
            problems.append('the robot fell')
        if report['max_com_outside_support_m'] > 0.0:
            problems.append(f'CoM {report["max_com_outside_support_m"] * 1000:.0f} mm outside '
                            f'the support polygon')
        if not report['mcap']:
            problems.append('no bag was recorded')
        if not feet_beyond:
            problems.append('the feet did not both end beyond the box')
        report['success'] = not problems
        report['reason'] = '; '.join(problems) or 'stepped over'
    report['wall_per_sim'] = report['wall_s'] / report['sim_duration_s'] \
        if report['sim_duration_s'] else None
    (out / 'report.json').write_text(json.dumps(report, indent=2, default=float) + '\n')
    print(f'stepover: {"SUCCESS" if report["success"] else "FAILED"}: {report["reason"]}; '
          f'contacts {report["collisions"]}, min CoM margin '
          f'{(report["min_com_margin_m"] or float("nan")) * 1000:.1f} mm, wall '
          f'{report["wall_s"]:.0f} s for {report["sim_duration_s"]:.1f} s simulated; '
          f'report {out / "report.json"}', flush=True)
    return 0 if report['success'] else 1


if __name__ == '__main__':
    sys.exit(exit_status(main, 'stepover'))
