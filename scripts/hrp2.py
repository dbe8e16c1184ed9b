#!/usr/bin/env python3
"""Drive a running HRP-2 graph from the command line (no system ROS 2 needed).

  scripts/hrp2.py up [--scenario stepover] [--depth D --height H ...] [--record] [--out DIR]
      start the whole graph (sim_bridge, rmc_controller, feasibility_server,
      stepover_planner, pivot_manager; the recorder with --record) and keep it running
      until Ctrl-C, printing how to reach it and the simulated time; node logs (and the
      bag) go into --out (default runs/<time>-up/)
  scripts/hrp2.py stepover [--depth D --height H] [--distance X] [--dry-run] [--wait]
  scripts/hrp2.py pivot [--sequences N] [--rotation-deg R] ... [--dry-run] [--wait]
  scripts/hrp2.py cancel            cancel the running task (step-over or pivot)
  scripts/hrp2.py stance [--wait]   feet side by side again (the front foot steps back)
  scripts/hrp2.py status [--follow] the last task status (--follow: a progress bar to the end)
  scripts/hrp2.py reset --scenario S [--depth D --height H ...]   /sim/reset
  scripts/hrp2.py feasibility --depth D --height H                /feasibility/check

The client commands find the graph that `up` started on this machine (its ROS domain is
written to a file in the temporary directory); --domain N or ROS_DOMAIN_ID choose another.
Each prints the service's answer in plain words. Exit status: 0 accepted/succeeded, 1
refused/failed/no graph, 2 bad arguments. Distances in metres, angles in degrees.
The obstacle position is always its near face: --distance X puts the face the robot
walks toward at x = X (the box centre is X + depth / 2).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402
from run_dirs import run_dir  # noqa: E402

UP_FILE = Path(tempfile.gettempdir()) / 'hrp2_up.json'   # the graph `up` keeps running
STATE_NAMES = {0: 'PENDING', 1: 'RUNNING', 2: 'SUCCEEDED', 3: 'FAILED', 4: 'CANCELED'}
FINAL_STATES = (2, 3, 4)


# -- command line ----------------------------------------------------------------------------
def _obstacle_flags(p: argparse.ArgumentParser, required: bool = False) -> None:
    p.add_argument('--depth', type=float, required=required, help='obstacle depth along x [m]')
    p.add_argument('--height', type=float, required=required, help='obstacle height [m]')
    p.add_argument('--width', type=float, help='obstacle width along y [m] (default 0.60)')
    p.add_argument('--distance', type=float,
                   help='x of the obstacle\'s near face [m] (default: where the scene has it)')


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--domain', type=int, help='ROS_DOMAIN_ID of the graph (default: '
                        'the one `up` started, else $ROS_DOMAIN_ID)')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    up = sub.add_parser('up', help='start the graph and keep it running')
    up.add_argument('--scenario', default='stepover', choices=('stand', 'stepover', 'pivot'))
    _obstacle_flags(up)
    up.add_argument('--record', action='store_true', help='also record an MCAP bag (OUT/bag)')
    up.add_argument('--out', help='new or empty directory for logs/ and bag/ '
                    '(default runs/<time>-up/)')
    so = sub.add_parser('stepover', help='request a step-over (/stepover/request)')
    _obstacle_flags(so)
    so.add_argument('--dry-run', action='store_true', help='plan only, do not move')
    so.add_argument('--wait', action='store_true', help='follow the task to its end')
    so.add_argument('--timeout', type=float, default=600.0, help='--wait limit [s]')
    pv = sub.add_parser('pivot', help='request a pivot (/pivot/request); 0 = paper value')
    pv.add_argument('--sequences', type=int, default=0, help='(paper: 2)')
    pv.add_argument('--rotation-deg', type=float, default=0.0, help='|phi| (paper: 15)')
    pv.add_argument('--inclination-deg', type=float, default=0.0, help='theta (paper: 5)')
    pv.add_argument('--axis-deg', type=float, default=0.0, help='axis angle (paper: 18.4)')
    pv.add_argument('--grasp-force', type=float, default=0.0, help='f_xd [N] (paper: 25)')
    pv.add_argument('--grasp-height', type=float, default=0.0, help='[m] (paper: 0.62)')
    pv.add_argument('--step-trigger', type=float, default=0.0, help='D [m] (paper: 0.05)')
    pv.add_argument('--start-time', type=float, default=0.0,
                    help='simulated time [s] to start at (0: as soon as planned); 3 s or '
                         'more ahead of the sim, the run repeats bit for bit')
    pv.add_argument('--dry-run', action='store_true', help='plan only, do not move')
    pv.add_argument('--wait', action='store_true', help='follow the task to its end')
    pv.add_argument('--timeout', type=float, default=900.0, help='--wait limit [s]')
    sub.add_parser('cancel', help='cancel the running task')
    sa = sub.add_parser('stance', help='front foot back beside the rear one '
                        '(/stepover/stance)')
    sa.add_argument('--wait', action='store_true', help='follow it to its end')
    sa.add_argument('--timeout', type=float, default=120.0, help='--wait limit [s]')
    st = sub.add_parser('status', help='the task status')
    st.add_argument('--follow', action='store_true',
                    help='progress bar until the running task ends (ends at once when none runs)')
    st.add_argument('--timeout', type=float, default=900.0, help='--follow limit [s]')
    rs = sub.add_parser('reset', help='reset the simulation (/sim/reset)')
    rs.add_argument('--scenario', required=True, choices=('stand', 'stepover', 'pivot'))
    _obstacle_flags(rs)
    fe = sub.add_parser('feasibility', help='ask the feasibility database')
    fe.add_argument('--depth', type=float, required=True, help='obstacle depth [m]')
    fe.add_argument('--height', type=float, required=True, help='obstacle height [m]')
    return parser.parse_args(argv)


def check_args(args) -> str:
    """The first unusable flag in words, '' when every flag is usable."""
    for name in ('depth', 'height', 'width', 'distance', 'timeout'):
        value = getattr(args, name, None)
        if value is not None and (not math.isfinite(value) or value <= 0.0):
            return f'--{name} must be a positive number, got {value}'
    for name in ('rotation_deg', 'inclination_deg', 'axis_deg', 'grasp_force', 'grasp_height',
                 'step_trigger'):
        value = getattr(args, name, None)
        if value is not None and (not math.isfinite(value) or value < 0.0):
            return (f'--{name.replace("_", "-")} must be 0 (the paper\'s value) or positive, '
                    f'got {value}')
    start_time = getattr(args, 'start_time', 0.0)
    if not math.isfinite(start_time) or start_time < 0.0:
        return f'--start-time must be 0 (at once) or a positive time, got {start_time}'
    if getattr(args, 'sequences', 0) < 0:
        return f'--sequences must be 0 (the paper\'s 2) or positive, got {args.sequences}'
    if args.command == 'stepover' and (args.depth is None) != (args.height is None):
        return 'give --depth and --height together (or neither: the box in the scene)'
    if args.command == 'stepover' and args.depth is None and (args.width or args.distance):
        return '--width/--distance need --depth and --height'
    if args.command in ('up', 'reset') and args.scenario != 'stepover' and any(
            getattr(args, n) is not None for n in ('depth', 'height', 'width', 'distance')):
        return f'obstacle flags belong to the stepover scenario, not {args.scenario}'
    if args.domain is not None and not 0 <= args.domain <= 101:
        return f'--domain must be 0..101, got {args.domain}'
    return ''


def _obstacle(args) -> dict:
    """Obstacle size and near-face x from the flags, the sim's defaults for the others."""
    from hrp2_description.mujoco_scene import ObstacleSpec
    d = ObstacleSpec()
    defaults = {'depth': d.depth, 'height': d.height, 'width': d.width,
                'distance': d.x - d.depth / 2}
    return {k: getattr(args, k) if getattr(args, k) is not None else v
            for k, v in defaults.items()}


# -- finding the graph -------------------------------------------------------------------------
def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
        return True
    except (ProcessLookupError, PermissionError):
        return False


def find_domain(args) -> tuple[int | None, str]:
    """The graph's domain id and where it came from (None and why when there is none)."""
    if args.domain is not None:
        return args.domain, '--domain'
    if UP_FILE.exists():
        try:
            up = json.loads(UP_FILE.read_text())
            if _alive(int(up['pid'])):
                return int(up['domain_id']), f'the graph `up` started (pid {up["pid"]})'
        except (ValueError, KeyError, OSError):
            pass
    if os.environ.get('ROS_DOMAIN_ID', '').isdigit():
        return int(os.environ['ROS_DOMAIN_ID']), 'ROS_DOMAIN_ID'
    return None, 'no running graph: start one with `scripts/hrp2.py up` (or give --domain)'


# -- up ----------------------------------------------------------------------------------------
def cmd_up(args) -> int:
    from hrp2_bringup.graph import Graph, NodeSpec, NodeStartError
    from hrp2_interfaces.msg import SimStatus, TaskStatus, WbcState
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    domain, source = find_domain(argparse.Namespace(domain=None))
    if domain is not None and source.startswith('the graph'):
        print(f'hrp2 up: a graph is already running on ROS_DOMAIN_ID {domain} ({source}); '
              'stop it first (Ctrl-C in its terminal)', file=sys.stderr)
        return 1
    out, problem = run_dir(args.out, 'up')
    if problem:
        print(f'hrp2 up: {problem}', file=sys.stderr)
        return 2
    logs, record = out / 'logs', (out if args.record else None)
    o = _obstacle(args)
    sim_params = {'scenario': args.scenario}
    if args.scenario == 'stepover':
        sim_params.update(obstacle_depth=o['depth'], obstacle_height=o['height'],
                          obstacle_width=o['width'], obstacle_x=o['distance'] + o['depth'] / 2)
    stop = {'now': False}
    for sig in (signal.SIGINT, signal.SIGTERM):   # also when started in the background,
        signal.signal(sig, lambda *_: stop.__setitem__('now', True))   # SIGINT ignored
    with Graph(logs) as graph:
        print(f'hrp2 up: starting on ROS_DOMAIN_ID {graph.domain_id} (logs in {logs})',
              flush=True)
        try:
            if record:
                graph.start(NodeSpec('hrp2_bringup', 'recorder', use_sim_time=False,
                                     parameters={'output_dir': str(record / 'bag')}))
                sim_params['recorder_node'] = 'recorder'   # the bag holds t = 0 on
            graph.start_all([   # at once: their start-ups overlap
                NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters=sim_params,
                         wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',)),
                NodeSpec('feasibility_service', 'feasibility_server', use_sim_time=False,
                         wait_for_services=('/feasibility/check',)),
                NodeSpec('rmc_controller', 'rmc_controller', use_sim_time=False,
                         parameters={'command_subscribers': 2 if record else 1},
                         wait_for_services=('/wbc/execute',)),
                NodeSpec('stepover_planner', 'stepover_planner',
                         wait_for_services=('/stepover/request',)),
                NodeSpec('pivot_manager', 'pivot_manager',
                         wait_for_services=('/pivot/request',))])
        except NodeStartError as exc:
            print(f'hrp2 up: {exc}', file=sys.stderr)
            return 1
        # visible is not flowing: a task sent before this is refused (no robot state yet)
        if not graph.wait_for_message(WbcState, '/wbc/state', timeout_s=60):
            print(f'hrp2 up: the controller did not come into the loop with the sim within '
                  f'60 s; see the logs in {logs}', file=sys.stderr)
            return 1
        UP_FILE.write_text(json.dumps({'domain_id': graph.domain_id, 'pid': os.getpid(),
                                       'scenario': args.scenario, 'logs': str(logs)}))
        print(f'hrp2 up: running, scenario {args.scenario}'
              + (f', recording into {record / "bag"}' if record else '') + '\n'
              f'  ROS_DOMAIN_ID={graph.domain_id}, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST '
              '(other ROS tools need both)\n'
              '  lockstep: the simulated time advances only as fast as the controller answers '
              '(/clock, /sim/status)\n'
              '  in another terminal: scripts/hrp2.py status --follow | stepover --dry-run | '
              'pivot | cancel | reset ...\n'
              '  Ctrl-C stops the graph', flush=True)
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        seen = {'sim': None, 'task': None}
        graph.node.create_subscription(SimStatus, '/sim/status',
                                       lambda m: seen.__setitem__('sim', m), qos)
        graph.node.create_subscription(TaskStatus, '/task/status',
                                       lambda m: seen.__setitem__('task', m), qos)
        last = time.monotonic()
        try:
            while not stop['now']:
                graph.spin_until(lambda: stop['now'], timeout_s=1.0)
                dead = [p.spec.label for p in graph.processes if not p.alive]
                if dead:
                    print(f'hrp2 up: {", ".join(dead)} exited; stopping the graph (logs in '
                          f'{logs})', file=sys.stderr)
                    return 1
                if time.monotonic() - last >= 10.0 and seen['sim'] is not None:
                    last = time.monotonic()
                    s, t = seen['sim'], seen['task']
                    sim_t = s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
                    task = (f'{t.task} {STATE_NAMES.get(t.state, t.state)} {t.phase}'
                            if t is not None else 'no task yet')
                    print(f'hrp2 up: sim time {sim_t:8.2f} s, {s.scenario}, lockstep misses '
                          f'{s.lockstep_misses}, {task}', flush=True)
        finally:
            if UP_FILE.exists() and json.loads(UP_FILE.read_text()).get('pid') == os.getpid():
                UP_FILE.unlink()
            print('hrp2 up: stopping the graph', flush=True)
    return 0


# -- client commands ---------------------------------------------------------------------------
def _client(args):
    from hrp2_bringup.graph import GraphClient
    domain, source = find_domain(args)
    if domain is None:
        print(f'hrp2: {source}', file=sys.stderr)
        return None
    return GraphClient(domain)


DISCOVERY_S = 10.0     # a graph on this machine is visible within a second or two


def _call(client, srv, name, request, timeout_s=60.0):
    try:
        return client.call(srv, name, request, timeout_s=timeout_s, discovery_s=DISCOVERY_S)
    except TimeoutError as exc:
        print(f'hrp2: {exc} (is the graph up, on ROS_DOMAIN_ID {client.domain_id}?)',
              file=sys.stderr)
        return None


def _bar(progress: float, width: int = 30) -> str:
    n = int(round(max(0.0, min(1.0, progress)) * width))
    return '[' + '#' * n + '.' * (width - n) + f'] {100 * progress:5.1f} %'


# status --follow: no /task/status this long after a task node was found means no task runs
# (a running task's status comes at 10 Hz)
NO_TASK_WAIT_S = 2.0


def follow(client, timeout_s: float, task_id: str = '') -> int:
    """Print the task's phases with a progress bar until it ends; 0 only on SUCCEEDED.
    Without ``task_id`` (``status --follow``): 0 at once when no task is running."""
    from hrp2_interfaces.msg import TaskStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    last = {'msg': None, 'phase': None}

    def on_status(msg):
        if task_id and msg.task_id != task_id:
            return
        last['msg'] = msg
    sub = client.node.create_subscription(
        TaskStatus, '/task/status', on_status,
        QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    tty = sys.stdout.isatty()
    deadline = time.monotonic() + timeout_s
    matched_at = None        # when this client first saw a task node's /task/status
    while time.monotonic() < deadline:
        client.spin_until(lambda: False, timeout_s=0.2)
        m = last['msg']
        if m is None:
            if matched_at is None and sub.get_publisher_count() > 0:
                matched_at = time.monotonic()
            if (not task_id and matched_at is not None
                    and time.monotonic() - matched_at > NO_TASK_WAIT_S):
                print('hrp2: no task is running (nothing to follow)', flush=True)
                return 0
            continue
        line = f'{m.task} {m.task_id}: {m.phase:18s} {_bar(m.progress)}'
        if tty:
            print('\r' + line, end='', flush=True)
        elif m.phase != last['phase']:
            print(line, flush=True)
        last['phase'] = m.phase
        if m.state in FINAL_STATES:
            print(('\n' if tty else '') + f'{m.task} {m.task_id}: '
                  f'{STATE_NAMES[m.state]}: {m.message}', flush=True)
            return 0 if m.state == TaskStatus.SUCCEEDED else 1
    print(f'\nhrp2: no end of the task within {timeout_s:.0f} s', file=sys.stderr)
    return 1


def _scene_near_face(client) -> float | None:
    """The near-face x of the obstacle the sim has (latched /scene/obstacle)."""
    from hrp2_interfaces.msg import Obstacle
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    got = []
    client.node.create_subscription(Obstacle, '/scene/obstacle', got.append, QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
        reliability=ReliabilityPolicy.RELIABLE))
    client.spin_until(lambda: bool(got), timeout_s=5.0)
    return got[-1].pose.position.x - got[-1].depth / 2 if got and got[-1].depth > 0 else None


def cmd_stepover(args, client) -> int:
    from hrp2_interfaces.msg import Obstacle
    from hrp2_interfaces.srv import RequestStepOver
    request = RequestStepOver.Request(dry_run=args.dry_run)
    if args.depth is not None:
        o = _obstacle(args)
        if args.distance is None:
            near = _scene_near_face(client)
            o['distance'] = near if near is not None else o['distance']
        request.obstacle = Obstacle(depth=o['depth'], height=o['height'], width=o['width'])
        request.obstacle.header.frame_id = 'world'
        request.obstacle.pose.position.x = o['distance'] + o['depth'] / 2
        request.obstacle.pose.orientation.w = 1.0
        what = (f'{o["depth"] * 1000:.0f} x {o["height"] * 1000:.0f} mm box, near face at '
                f'x = {o["distance"]:.3f} m')
    else:
        what = 'the box in the scene'
    return _request_task(
        args, client, RequestStepOver, '/stepover/request', request, f'step-over of {what}',
        lambda r: (f'step length {r.step_length * 1000:.0f} mm, planned clearance '
                   f'{r.min_clearance * 1000:.1f} mm, {r.duration:.1f} s'))


def _request_task(args, client, srv_type, name: str, request, what: str, numbers) -> int:
    """Call a task's request service, print its answer (``numbers(response)`` when
    accepted) and, with ``--wait``, follow the task to its end."""
    r = _call(client, srv_type, name, request, timeout_s=120.0)
    if r is None:
        return 1
    if not r.accepted:
        print(f'{what}: refused: {r.message}')
        return 1
    print(f'{what}: {"planned (dry run)" if args.dry_run else "accepted"} {r.task_id}: '
          f'{numbers(r)}\n  {r.message}')
    if args.wait and not args.dry_run:
        return follow(client, args.timeout, r.task_id)
    return 0


def cmd_pivot(args, client) -> int:
    from hrp2_interfaces.srv import RequestPivot
    deg = math.radians
    request = RequestPivot.Request(
        sequences=args.sequences, rotation_angle=deg(args.rotation_deg),
        inclination_angle=deg(args.inclination_deg), axis_angle=deg(args.axis_deg),
        step_trigger_distance=args.step_trigger, grasp_height=args.grasp_height,
        grasp_force=args.grasp_force, start_time=args.start_time, dry_run=args.dry_run)
    return _request_task(
        args, client, RequestPivot, '/pivot/request', request, 'pivot',
        lambda r: (f'predicted displacement {r.predicted_displacement * 1000:.0f} mm, '
                   f'{r.duration:.1f} s'))


def cmd_cancel(args, client) -> int:
    from std_srvs.srv import Trigger
    answers = []
    for name in ('/stepover/cancel', '/pivot/cancel'):
        r = _call(client, Trigger, name, Trigger.Request(), timeout_s=10.0)
        if r is not None:
            answers.append(r.success)
            print(f'{name}: {"canceling" if r.success else "not canceled"}: {r.message}')
    return 0 if any(answers) else 1


def cmd_stance(args, client) -> int:
    from std_srvs.srv import Trigger
    r = _call(client, Trigger, '/stepover/stance', Trigger.Request(), timeout_s=30.0)
    if r is None:
        return 1
    print(f'stance: {"accepted" if r.success else "refused"}: {r.message}')
    if not r.success:
        return 1
    return follow(client, args.timeout, r.message.split(':')[0]) if args.wait else 0


def cmd_status(args, client) -> int:
    from hrp2_interfaces.msg import SimStatus
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    if args.follow:
        return follow(client, args.timeout)
    got = []
    client.node.create_subscription(SimStatus, '/sim/status', got.append,
                                    QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE))
    if not client.spin_until(lambda: bool(got), timeout_s=5.0):
        print(f'hrp2: no /sim/status on ROS_DOMAIN_ID {client.domain_id} within 5 s',
              file=sys.stderr)
        return 1
    s = got[-1]
    sim_t = s.header.stamp.sec + s.header.stamp.nanosec * 1e-9
    print(f'sim: scenario {s.scenario}, {"running" if s.running else "STOPPED"} at '
          f'{sim_t:.2f} s, {s.lockstep_misses} lockstep misses, {s.rejected_commands} rejected '
          f'and {s.clamped_commands} clamped commands; {s.message}')
    from hrp2_interfaces.msg import TaskStatus
    task = []
    client.node.create_subscription(TaskStatus, '/task/status', task.append,
                                    QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    if client.spin_until(lambda: bool(task), timeout_s=1.0):
        m = task[-1]
        print(f'task: {m.task} {m.task_id} {STATE_NAMES.get(m.state, m.state)} {m.phase} '
              f'{_bar(m.progress)} {m.message}')
    else:
        print('task: none running')
    return 0


def cmd_reset(args, client) -> int:
    from hrp2_interfaces.srv import ResetSim
    request = ResetSim.Request(scenario=args.scenario)
    if args.scenario == 'stepover':
        o = _obstacle(args)
        request.obstacle.depth, request.obstacle.height = o['depth'], o['height']
        request.obstacle.width = o['width']
        request.obstacle.pose.position.x = o['distance'] + o['depth'] / 2
        request.obstacle.pose.orientation.w = 1.0
    r = _call(client, ResetSim, '/sim/reset', request)
    if r is None:
        return 1
    print(f'/sim/reset: {"done" if r.success else "refused"}: {r.message}')
    return 0 if r.success else 1


def cmd_feasibility(args, client) -> int:
    from hrp2_interfaces.srv import CheckFeasibility
    r = _call(client, CheckFeasibility, '/feasibility/check',
              CheckFeasibility.Request(depth=args.depth, height=args.height))
    if r is None:
        return 1
    box = f'{args.depth * 1000:.0f} x {args.height * 1000:.0f} mm box'
    if not r.feasible:
        print(f'{box}: NOT feasible: {r.message}')
        return 1
    print(f'{box}: feasible (h_max at this depth {r.max_height_for_depth * 1000:.0f} mm, '
          f'w_max at this height {r.max_depth_for_height * 1000:.0f} mm; step length '
          f'{r.step_length_vo1 * 1000:.0f} mm)\n  {r.message}')
    return 0


def main(argv=None) -> int:
    args = parse_args(argv)
    problem = check_args(args)
    if problem:
        print(f'hrp2: {problem}', file=sys.stderr)
        return 2
    project_env.ensure()
    if args.command == 'up':
        return cmd_up(args)
    client = _client(args)
    if client is None:
        return 1
    try:
        return {'stepover': cmd_stepover, 'pivot': cmd_pivot, 'cancel': cmd_cancel,
                'stance': cmd_stance,
                'status': cmd_status, 'reset': cmd_reset,
                'feasibility': cmd_feasibility}[args.command](args, client)
    except KeyboardInterrupt:
        return 1
    finally:
        client.close()


if __name__ == '__main__':
    try:
        sys.exit(main())
    except BrokenPipeError:        # `hrp2.py status | head -1`: the reader stopped early
        sys.stdout = open(os.devnull, 'w')
        sys.exit(1)
