#!/usr/bin/env python3
"""Replay a recorded run: republish it, inspect it, redraw its figures, check its report,
re-simulate it — from the bag alone.

RUN is a run directory (what stepover.py / pivot.py write: bag/ and report.json), its bag
directory or the .mcap file. Modes (one at a time):

  (none)        republish every topic through rclpy with its recorded type and QoS (latched
                topics stay latched; with --start, their last message before it is put up
                first) at the recorded timing, /clock included, so nodes with
                use_sim_time follow the bag. --rate, --loop, --topics, --start/--end,
                --delay.
                Publishes on the ROS_DOMAIN_ID of the environment.
  --info        duration, start/end, message count, per-topic type, count and QoS; a bag
                cut short (recorder killed) is read as far as it goes and said so.
  --plot OUT    the run's figures, from the bag alone, as the task script drew them.
  --check       the physical numbers of report.json re-derived from the bag alone (contacts,
                clearance, CoM margin against the sole-floor contacts the sim measured,
                fall, grasp forces, box displacement) and compared; exit 1 on any
                difference beyond --tolerance.
  --resim       the recorded /joint_commands fed into a fresh simulation of the recorded
                scene (/sim/scene), the bridge's lockstep order; the states compared with
                the recorded ones: bit-identical, or the largest deviation per quantity.

Exit codes: 0 done (check passed, re-simulation within --tolerance), 1 a check or
re-simulation differs or the bag is incomplete, 2 bad arguments or an unusable run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402

# report.json fields --check re-derives, per task (dotted paths into nested fields)
COMMON_CHECKS = ['collisions', 'leg_contacts', 'fell', 'floor_contacts', 'min_base_z_m',
                 'sim_duration_s', 'min_com_margin_m', 'max_com_outside_support_m',
                 'base_displacement_m']
CHECKS = {
    'stepover': COMMON_CHECKS + ['min_clearance_m', 'final_heel_x_m.left',
                                 'final_heel_x_m.right'],
    'pivot': COMMON_CHECKS + [
        'object_displacement_m.x', 'object_displacement_m.y', 'object_displacement_m.yaw',
        'object_max_tilt_deg', 'object_final_tilt_deg', 'grasp_force.l.mean_n',
        'grasp_force.r.mean_n', 'grasp_force.l.rms_error_n', 'grasp_force.r.rms_error_n',
        'grasp_force_min_n', 'grasp_force_min_motion_phase_n', 'sbp_error_max_m',
        'sbp_error_max_sequences_m', 'sbp_error_max_stepping_m',
        'steps_taken', 'predicted_displacement_m.x'],
}
RESIM_TOPICS = ('/sim/scene', '/joint_commands', '/joint_states', '/odom', '/scene/object',
                '/sim/status')


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('run', help='run directory, bag directory or .mcap file')
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument('--info', action='store_true', help='print what the bag holds')
    mode.add_argument('--plot', metavar='OUT', help='redraw the figures into OUT/')
    mode.add_argument('--check', action='store_true',
                      help='re-derive report.json\'s physical numbers from the bag')
    mode.add_argument('--resim', action='store_true',
                      help='re-simulate the recorded commands and compare the states')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='republishing speed, 1 = as recorded (default 1)')
    parser.add_argument('--loop', action='store_true', help='republish until Ctrl-C')
    parser.add_argument('--topics', default='',
                        help='comma-separated topics to republish (default: all)')
    parser.add_argument('--start', type=float, default=0.0,
                        help='republish from this many seconds into the bag')
    parser.add_argument('--end', type=float, default=None,
                        help='republish up to this many seconds into the bag')
    parser.add_argument('--delay', type=float, default=1.0,
                        help='wait this long before the first message, so that subscribers '
                             'discover the publishers, then up to as long again until every '
                             'subscriber the graph shows is matched [s] (default 1)')
    parser.add_argument('--tolerance', type=float, default=None,
                        help='--check: largest accepted difference (SI units, default 1e-9: '
                             'the same bag gives the same numbers); --resim: largest '
                             'accepted state deviation (default 0: bit-identical)')
    return parser.parse_args(argv)


def check_args(args) -> str:
    """A message for the first bad argument, '' when all are usable."""
    if not math.isfinite(args.rate) or args.rate <= 0.0:
        return f'--rate must be a positive number, got {args.rate}'
    if not math.isfinite(args.start) or args.start < 0.0:
        return f'--start must be >= 0 s, got {args.start}'
    if args.end is not None and (not math.isfinite(args.end) or args.end <= args.start):
        return f'--end must be after --start ({args.start} s), got {args.end}'
    if not math.isfinite(args.delay) or args.delay < 0.0:
        return f'--delay must be >= 0 s, got {args.delay}'
    if args.tolerance is not None and (not math.isfinite(args.tolerance)
                                       or args.tolerance < 0.0):
        return f'--tolerance must be >= 0, got {args.tolerance}'
    republish_only = args.loop or args.topics or args.start or args.end is not None \
        or args.rate != 1.0 or args.delay != 1.0
    if republish_only and (args.info or args.plot or args.check or args.resim):
        return '--rate, --loop, --topics, --start, --end and --delay apply to republishing only'
    if args.plot and Path(args.plot).is_file():
        return f'--plot {args.plot} is a file; give a directory'
    return ''


def detect_task(info, report: dict | None) -> str:
    """'stepover' or 'pivot': from report.json, else from the recorded topics."""
    if report and report.get('task') in CHECKS:
        return report['task']
    if info.topic('/pivot/plan_summary'):
        return 'pivot'
    if info.topic('/stepover/plan') or info.topic('/stepover/plan_summary'):
        return 'stepover'
    return ''


def task_tools(task: str):
    """(read_bag, measure, figures) of a task's report module."""
    if task == 'pivot':
        from pivot_manager.report import figures, measure, read_bag
    else:
        from stepover_planner.report import figures, measure, read_bag
    return read_bag, measure, figures


def run_plot(files, task: str, out: Path) -> int:
    read_bag, _, figures = task_tools(task)
    written = figures(read_bag(files.mcap), out)
    if not written:
        print(f'replay: the bag holds no {task} plan to draw', file=sys.stderr)
        return 1
    print('\n'.join(f'replay: wrote {p}' for p in written))
    return 0


def run_check(files, report: dict | None, task: str, tolerance: float) -> int:
    from hrp2_bringup.bag_replay import compare, format_comparison
    if files.report is None:
        print(f'replay: no report.json beside the bag in {files.run_dir}; nothing to check '
              'against', file=sys.stderr)
        return 2
    if report is None:
        print(f'replay: {files.report} is not readable JSON', file=sys.stderr)
        return 1
    read_bag, measure, _ = task_tools(task)
    print(f'replay: re-deriving the {task} numbers from {files.mcap.name} ...', flush=True)
    t0 = time.monotonic()
    recomputed = measure(read_bag(files.mcap))
    rows = compare(report, recomputed, CHECKS[task], tolerance)
    print(format_comparison(rows))
    bad = [r.name for r in rows if not r.ok]
    print(f'replay: {len(rows) - len(bad)} of {len(rows)} metrics agree within {tolerance:g} '
          f'({time.monotonic() - t0:.1f} s)' + (f'; DIFFERENT: {", ".join(bad)}' if bad else ''))
    return 1 if bad else 0


def run_resim(files, tolerance: float) -> int:
    from hrp2_sim_bridge.resimulate import ResimError, resimulate
    from hrp2_tasks.run_statistics import read_topics
    print(f'replay: re-simulating {files.mcap.name} ...', flush=True)
    t0 = time.monotonic()
    bag = read_topics(files.mcap, RESIM_TOPICS)
    try:
        result = resimulate(bag, progress=lambda f: print(f'replay: resim {f * 100:5.1f} %',
                                                          flush=True))
    except ResimError as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 1
    print(f'{"quantity":26s} {"max |recorded - resimulated|":>30s}')
    for name, value in result.max_deviation.items():
        print(f'{name:26s} {value:30.3g}')
    misses = ('unknown' if result.lockstep_misses is None else str(result.lockstep_misses))
    if not result.ticks:
        print(f'replay: the bag holds no state at a re-simulated tick: nothing to compare '
              f'({result.commands} commands applied)', file=sys.stderr)
        return 1
    verdict = 'bit-identical' if result.identical else (
        f'first difference at t = {result.first_difference_s:.3f} s')
    print(f'replay: {result.ticks} states compared, {result.commands} commands applied, '
          f'recorded lockstep misses {misses}: {verdict} ({time.monotonic() - t0:.1f} s)')
    if result.first_state_s:
        print(f'replay: the bag\'s states start at t = {result.first_state_s:.3f} s (its '
              f'recorder subscribed late): re-simulated from t = 0 with the recorded commands, '
              f'compared from there')
    if result.tail_states:
        print(f'replay: the last {result.tail_states} recorded states follow the one the '
              f'last recorded command answers and are not compared (the graph stopped: their '
              f'commands were not sent or not recorded, and whether the sim got that last one '
              f'the bag does not show)')
    if result.missing_commands:
        gaps = result.missing_commands
        print(f'replay: {len(gaps)} ticks have no recorded command (first at t = '
              f'{gaps[0]:.3f} s, last at {gaps[-1]:.3f} s): the bag does not hold everything '
              f'the sim was sent there')
    worst = max(result.max_deviation.values(), default=0.0)
    return 0 if worst <= tolerance else 1


def _await_subscribers(node, pubs: dict, delay_s: float) -> None:
    """Let subscribers discover the publishers: ``delay_s``, then up to ``delay_s`` more until
    every subscription the graph shows on a topic is matched by its publisher (a message
    published before that is lost to a volatile subscriber)."""
    time.sleep(delay_s)
    deadline = time.monotonic() + delay_s
    while time.monotonic() < deadline:
        if all(pub.get_subscription_count() >= len(node.get_subscriptions_info_by_topic(topic))
               for topic, pub in pubs.items()):
            return
        time.sleep(0.05)


def _await_acknowledgements(pubs: dict, timeout_s: float) -> None:
    """Before the process ends: let reliable subscribers acknowledge what was published
    (the last messages were lost to a subscriber when the replay exited right away)."""
    from rclpy.duration import Duration
    deadline = time.monotonic() + timeout_s
    for pub in pubs.values():
        left = deadline - time.monotonic()
        if left <= 0.0:
            return
        pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))


def run_republish(files, info, args) -> int:
    import rclpy
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    from hrp2_bringup.bag_replay import raw_messages
    from hrp2_bringup.recorder_node import message_class
    from hrp2_description.world_constants import STATE_HISTORY_DEPTH
    wanted = [t.strip() for t in args.topics.split(',') if t.strip()]
    unknown = [t for t in wanted if info.topic(t) is None]
    if unknown:
        print(f'replay: not in the bag: {", ".join(unknown)}; recorded: '
              f'{", ".join(t.name for t in info.topics)}', file=sys.stderr)
        return 2
    topics = [t for t in info.topics if (not wanted or t.name in wanted) and t.count]
    start_ns = info.start_ns + int(args.start * 1e9)
    end_ns = info.start_ns + int(args.end * 1e9) if args.end is not None else None
    if start_ns > info.end_ns:
        print(f'replay: --start {args.start:g} s is past the end of the bag '
              f'({(info.end_ns - info.start_ns) * 1e-9:.1f} s long)', file=sys.stderr)
        return 2
    rclpy.init()
    node = rclpy.create_node('bag_replay')
    pubs = {}
    for t in topics:
        # the recorded reliability and durability; the history at least as deep as the
        # graph's own state streams (bags recorded before were 100 deep)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=max(t.depth, STATE_HISTORY_DEPTH),
            reliability=(ReliabilityPolicy.BEST_EFFORT if t.best_effort
                         else ReliabilityPolicy.RELIABLE),
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if t.latched
                        else DurabilityPolicy.VOLATILE))
        try:
            pubs[t.name] = node.create_publisher(message_class(t.type_name), t.name, qos)
        except (ImportError, AttributeError, ValueError) as exc:
            print(f'replay: skipping {t.name} [{t.type_name}]: {exc}', file=sys.stderr)
    # what is replayed: a window that runs past the bag's end stops at its last message
    span = (min(end_ns, info.end_ns) if end_ns is not None else info.end_ns) - start_ns
    span *= 1e-9
    print(f'replay: {len(pubs)} topics, {span:.1f} s of bag at x{args.rate:g} on '
          f'ROS_DOMAIN_ID={os.environ.get("ROS_DOMAIN_ID", "0")} (Ctrl-C stops)', flush=True)
    # latched topics recorded before --start (the robot description, the scene) are put up
    # first, so that the graph sees what it would have seen at that point of the run
    before = {}
    latched = [t.name for t in topics if t.latched and t.name in pubs]
    if latched and args.start > 0.0:
        for topic, _, data in raw_messages(files.mcap, latched, None, start_ns):
            before[topic] = data
    _await_subscribers(node, pubs, args.delay)
    for topic, data in before.items():
        pubs[topic].publish(data)
    total = 0
    try:
        while True:
            wall0, first_ns, next_print, sent = time.monotonic(), None, 0.0, 0
            for topic, log_ns, data in raw_messages(files.mcap, list(pubs), start_ns, end_ns):
                if first_ns is None:
                    first_ns = log_ns
                due = wall0 + (log_ns - first_ns) * 1e-9 / args.rate
                delay = due - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                pubs[topic].publish(data)
                sent += 1
                now = time.monotonic()
                if now >= next_print:
                    bag_s = (log_ns - first_ns) * 1e-9
                    print(f'replay: {bag_s:7.2f} / {span:.2f} s  {sent:8d} msgs  '
                          f'x{bag_s / max(now - wall0, 1e-9):.2f}', flush=True)
                    next_print = now + 1.0
            total += sent
            wall = time.monotonic() - wall0
            print(f'replay: published {sent} messages, {span:.2f} s of bag in {wall:.2f} s '
                  f'(x{span / max(wall, 1e-9):.2f}, asked x{args.rate:g})', flush=True)
            if not args.loop:
                break
    except KeyboardInterrupt:
        print(f'replay: stopped after {total} messages', flush=True)
    finally:
        # up to 10 s (it returns as soon as all is acknowledged): with 2 s for all the
        # topics together, a loaded machine lost the last /joint_states of a window (1 of 1095)
        _await_acknowledgements(pubs, timeout_s=10.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def main(argv=None) -> int:
    args = parse_args(argv)
    problem = check_args(args)
    if problem:
        print(f'replay: {problem}', file=sys.stderr)
        return 2
    project_env.ensure()
    from hrp2_bringup.bag_replay import ReplayError, bag_info, locate
    try:
        files = locate(args.run)
        info = bag_info(files.mcap)
    except (ReplayError, OSError) as exc:
        print(f'replay: {exc}', file=sys.stderr)
        return 2
    if args.info:
        print(info.format())
        return 0 if info.complete else 1
    if not info.complete and (args.check or args.resim or args.plot):
        print(f'replay: {files.mcap} is incomplete: {info.problem}; {info.message_count} '
              f'messages readable over {info.duration_s:.1f} s. Checks, figures and '
              're-simulation need the whole run.', file=sys.stderr)
        return 1
    report = None
    if files.report is not None:
        try:
            report = json.loads(files.report.read_text())
        except (OSError, ValueError):
            report = None
    task = detect_task(info, report)
    if (args.check or args.plot) and not task:
        print('replay: the bag is neither a step-over nor a pivot run (no plan recorded)',
              file=sys.stderr)
        return 2
    if args.plot:
        return run_plot(files, task, Path(args.plot))
    if args.check:
        return run_check(files, report, task,
                         1e-9 if args.tolerance is None else args.tolerance)
    if args.resim:
        return run_resim(files, 0.0 if args.tolerance is None else args.tolerance)
    return run_republish(files, info, args)


if __name__ == '__main__':
    sys.exit(main())
