#!/usr/bin/env python3
"""Benchmarks of the project, written as JSON (DESIGN §8).

Output: ``{"machine": {...}, "results": [{"name", "median_s", "p99_s", "n", "baseline",
"ratio", ...}]}`` where ``baseline`` names another result of the same run and ``ratio`` is
median / baseline median. Each benchmark is a function registered in ``BENCHMARKS``; later
issues add theirs there.

Benchmarks:
  recorder_msgs_per_s   lossless throughput of the recorder node: a second process publishes
                        30-joint JointState messages at increasing rates for 3 s each;
                        the highest rate at which the bag holds every message is reported
                        (median_s = seconds per message at that rate).
  mj_step_raw           raw mujoco.mj_step of the stepover scene, 5 physics steps
                        (one control period), timed per period.
  sim_bridge_step       one tick of the sim_bridge node in this process (lockstep off, no
                        subscribers): 5 physics steps plus building and publishing every
                        state topic; baseline mj_step_raw, timed in turn with it (blocks
                        of 250 periods).
  feasibility_db_build  one whole build of the feasibility database on 2 processes; also
                        feasibility_depth, the time per depth inside that build.
  feasibility_check_rtt /feasibility/check round trip, client and server in two processes.
  controller_tick       the whole work of one controller tick (state in, command out, then
                        the next QP's matrices, no DDS) over a weight shift and foot lift
                        on each side; baseline pink_diff_ik, timed in turn with it (blocks
                        of 250 ticks); also controller_latency, state in to command out of
                        the same ticks.
  pink_diff_ik          a Pink differential-IK step (CoM, both feet, posture tasks) on the
                        same URDF and configuration, with the fastest of its QP backends
                        here (daqp, osqp, quadprog, proxqp: pink_diff_ik_<backend> each,
                        timed alone on the configurations of a first run).
  stepover_plan         the whole step-over plan search for the paper's 50 x 150 mm box;
                        baseline stepover_plan_attempt (one build-and-check of the accepted
                        parameters); also stepover_plan_easy (100 x 100 mm).
  stepover_e2e_wall_per_sim  scripts/stepover.py, paper case, 5 runs: wall / simulated time
                        while the plan executes in the whole graph.
  tick_profile_<part>   where each lockstep tick of the first of those runs went, from its
                        bag (hrp2_bringup.tick_profile: controller, command_to_state, tick,
                        and in parallel sim_rest_out, controller_state_out), median and p99;
                        figure docs/figures/tick_profile.png.
  pivot_plan, pivot_sequence_piece, pivot_e2e_wall_per_sim, pivot_tick_profile_<part>
                        the same for the pivot.
  replay_check_s        replay.py --check's re-derivation of a paper step-over bag; baseline
                        replay_bag_read_s (decoding the same topics).
  replay_bag_read_s     decoding those topics with read_topics; baseline bag_read_mcap_ros2_s
                        (mcap_ros2's reader and decoder, the GC off as in read_topics).
  replay_rate_accuracy  republishing rate achieved against requested (x1 .. x32, a 4 s
                        window) and the fastest rate with every /joint_states received.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Callable

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402

BLOCK, BLOCKS = 250, 12        # peers timed in turn: blocks of this many samples, this many each
RECORDER_RATES_HZ = (500, 1000, 2000, 4000, 8000, 12000, 16000)
RECORDER_DURATION_S = 3.0
E2E_RUNS = 5                   # whole-graph task runs per e2e benchmark (the median of these)


def _load_publisher(rate: float, duration: float) -> None:
    """Child mode: publish JointState at ``rate`` for ``duration`` once a reader matched."""
    import rclpy
    from sensor_msgs.msg import JointState
    rclpy.init()
    node = rclpy.create_node('bench_load_publisher')
    pub = node.create_publisher(JointState, '/bench/joints', 1000)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    msg = JointState(name=[f'joint_{i:02d}' for i in range(30)], position=[0.1] * 30,
                     velocity=[0.0] * 30, effort=[0.0] * 30)
    n = int(rate * duration)
    start = time.monotonic()
    for k in range(n):
        msg.position[0] = float(k)
        pub.publish(msg)
        wait = start + (k + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    elapsed = time.monotonic() - start
    from rclpy.serialization import serialize_message
    size = len(serialize_message(msg))
    print(f'published {n} in {elapsed:.3f} s, cdr bytes {size}', flush=True)
    time.sleep(1.0)
    node.destroy_node()
    rclpy.try_shutdown()


def bench_recorder(results: list[dict]) -> None:
    """Highest lossless recorder rate (see module docstring)."""
    from hrp2_bringup.graph import Graph, NodeSpec
    from mcap.reader import make_reader
    best = None
    for rate in RECORDER_RATES_HZ:
        with tempfile.TemporaryDirectory() as tmp:
            graph = Graph(Path(tmp) / 'logs', use_sim_time=False)
            try:
                bag = Path(tmp) / 'bag'
                rec = graph.start(NodeSpec('hrp2_bringup', 'recorder', use_sim_time=False,
                                           parameters={'output_dir': str(bag)}))
                pub = graph.start(NodeSpec('bench', 'load_publisher', command=(
                    sys.executable, __file__, '--_load-publisher', str(rate),
                    str(RECORDER_DURATION_S))), wait=False)
                pub.popen.wait(timeout=120)
                words = pub.stderr_tail().split()
                published, elapsed, size = int(words[-7]), float(words[-5]), int(words[-1])
                graph.stop_process(rec)
            finally:
                graph.stop()
            with open(bag / 'bag_0.mcap', 'rb') as f:
                summary = make_reader(f).get_summary()
            channel = next(c.id for c in summary.channels.values() if c.topic == '/bench/joints')
            recorded = summary.statistics.channel_message_counts.get(channel, 0)
            achieved = published / elapsed
            print(f'  recorder at {rate:5d} Hz: achieved {achieved:7.0f} msg/s, '
                  f'recorded {recorded}/{published}', flush=True)
            if recorded != published:
                break
            best = {'rate': achieved, 'bytes_per_s': achieved * size, 'n': published}
    if best is None:
        results.append({'name': 'recorder_msgs_per_s', 'median_s': None, 'p99_s': None,
                        'n': 0, 'baseline': None, 'ratio': None,
                        'note': f'lost messages already at {RECORDER_RATES_HZ[0]} Hz'})
        return
    results.append({'name': 'recorder_msgs_per_s', 'median_s': 1.0 / best['rate'],
                    'p99_s': None, 'n': best['n'], 'baseline': None, 'ratio': None,
                    'msgs_per_s': best['rate'], 'mb_per_s': best['bytes_per_s'] / 1e6,
                    'note': 'highest tested publish rate with zero loss; '
                            f'rates tried {list(RECORDER_RATES_HZ)} Hz; mb_per_s counts the CDR '
                            'payload bytes (the file itself is zstd-compressed)'})


def _timings(fn: Callable[[], None], n: int) -> list[float]:
    out = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _entry(name: str, samples: list[float], baseline: str | None = None, **extra) -> dict:
    import numpy as np
    return {'name': name, 'median_s': float(np.median(samples)),
            'p99_s': float(np.percentile(samples, 99)), 'n': len(samples),
            'baseline': baseline, 'ratio': None, **extra}


def bench_sim(results: list[dict]) -> None:
    """Raw mj_step of the stepover scene vs one bridge tick (lockstep off, no subscribers).

    Both are timed per control period (5 physics steps) in this process, in alternating
    blocks of ``BLOCK`` periods (each side's loop hot within its block, the machine's drift
    shared by both: timed one after the other, the ratio of the same code read 1.72 and 2.22
    in two runs of 2026-12-24).
    """
    import mujoco
    import rclpy
    from hrp2_description.mujoco_scene import default_scene
    from hrp2_sim_bridge.sim_bridge_node import SimBridge
    from hrp2_sim_bridge.simulation import Simulation
    sim = Simulation(default_scene('stepover'))
    rclpy.init(args=['bench', '--ros-args', '-p', 'scenario:=stepover',
                     '-p', 'lockstep:=false', '-p', 'real_time_factor:=0.0'])
    raw, bridge = [], []
    try:
        node = SimBridge(start_loop=False)
        for _ in range(BLOCKS):
            raw += _timings(lambda: mujoco.mj_step(sim.model, sim.data, nstep=5), BLOCK)
            bridge += _timings(node.tick, BLOCK)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    results.append(_entry('mj_step_raw', raw, unit='s per 5 ms control period',
                          steps_per_s=5 / float(sorted(raw)[len(raw) // 2])))
    results.append(_entry('sim_bridge_step', bridge, baseline='mj_step_raw',
                          unit='s per tick (5 physics steps + all state topics)',
                          steps_per_s=5 / float(sorted(bridge)[len(bridge) // 2])))


def bench_feasibility_build(results: list[dict]) -> None:
    """Whole feasibility database build (2 processes) and the time per depth."""
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    from feasibility_service.database import build_database
    t0 = time.perf_counter()
    db = build_database(processes=2, verbose=False)
    total = time.perf_counter() - t0
    per_depth = [r['time_s'] for r in db['depths']]
    results.append({'name': 'feasibility_db_build', 'median_s': total, 'p99_s': None, 'n': 1,
                    'baseline': None, 'ratio': None, 'depths': len(per_depth),
                    'note': 'one whole build on 2 processes'})
    results.append(_entry('feasibility_depth', per_depth, baseline=None,
                          note='wall time per depth inside the build (first depth: multi-start)'))


def bench_feasibility_rtt(results: list[dict]) -> None:
    """Round trip of /feasibility/check between two processes over Fast DDS."""
    from hrp2_bringup.graph import Graph, NodeSpec
    from hrp2_interfaces.srv import CheckFeasibility
    with tempfile.TemporaryDirectory() as tmp:
        graph = Graph(Path(tmp), use_sim_time=False)
        try:
            graph.start(NodeSpec('feasibility_service', 'feasibility_server',
                                 use_sim_time=False, wait_for_services=('/feasibility/check',)))
            client = graph.node.create_client(CheckFeasibility, '/feasibility/check')
            client.wait_for_service(timeout_sec=10)
            request = CheckFeasibility.Request(depth=0.05, height=0.15)

            def call():
                future = client.call_async(request)
                assert graph.wait_future(future, 5.0) and future.result().feasible
            for _ in range(50):
                call()
            samples = _timings(call, 1000)
        finally:
            graph.stop()
    results.append(_entry('feasibility_check_rtt', samples))


def _controller_run(tick_hook: Callable | None = None,
                    prepare: bool = True) -> tuple[list[float], list[float], list]:
    """Our controller over the benchmark's motion, simulated in MuJoCo in this process (the
    simulation is not timed): stand 0.5 s, then the weight shift and 5 cm foot lift plan on
    the left foot and its mirror. Returns each tick's whole work (the tick, then
    ``prepare_next`` as the node calls it once the command is out), its latency (state in
    to command out: the tick alone) and the reference configuration after it;
    ``tick_hook(q, ours)`` runs beside each tick (see :func:`bench_controller`)."""
    import pinocchio as pin
    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.mujoco_scene import default_scene
    from hrp2_sim_bridge.simulation import Simulation
    from rmc_controller.controller import ControllerCore
    from hrp2_tasks.plan_builder import weight_shift_and_lift
    core = ControllerCore()
    sim = Simulation(default_scene('stand'))
    work, latency, configurations = [], [], []

    def tick():
        s = sim.state()
        q = core.measured_configuration(s.joint_positions, s.base_position, s.base_quat_xyzw)
        wrenches = {k: w.force for k, w in s.wrenches.items()}

        def ours():
            t0 = time.perf_counter()
            out = core.tick(sim.time, q, wrenches)
            t1 = time.perf_counter()
            if prepare:
                core.prepare_next()
            work.append(time.perf_counter() - t0)
            latency.append(t1 - t0)
            return out
        out = tick_hook(core.wbc.q.copy(), ours) if tick_hook else ours()
        configurations.append(core.wbc.q.copy())
        sim.set_command(JOINT_NAMES, out.command)
        sim.step()
        return out
    for _ in range(100):
        out = tick()
    pose = {n: pin.SE3ToXYZQUAT(core.wbc.frame_pose(n)) for n in ('l_sole', 'r_sole',
                                                                   'base_link')}
    for stance in ('left', 'right'):
        plan = weight_shift_and_lift(out.com_reference, pose['l_sole'], pose['r_sole'],
                                     pose['base_link'], stance=stance)
        core.start_plan(plan, sim.time)
        for _ in range(plan.n + 20):
            out = tick()
    return work, latency, configurations


def _pink_solver(model, q0, solver: str) -> Callable:
    """A Pink differential-IK step (CoM + both feet + posture, targets at ``q0``) with one
    QP backend, as a function of the configuration (raises NoSolutionFound)."""
    import pink
    import pinocchio as pin
    from pink.tasks import ComTask, FrameTask, PostureTask
    tasks = [ComTask(cost=10.0), FrameTask('l_sole', 100.0, 100.0),
             FrameTask('r_sole', 100.0, 100.0), PostureTask(cost=0.1)]
    data = model.createData()
    config = pink.Configuration(model, data, q0)
    tasks[0].set_target(pin.centerOfMass(model, data, q0))
    for task in tasks[1:3]:
        task.set_target(config.get_transform_frame_to_world(task.frame))
    tasks[3].set_target(q0)

    def step(q):
        pink.solve_ik(pink.Configuration(model, data, q), tasks, 0.005, solver=solver,
                      safety_break=False)
    return step


def bench_controller(results: list[dict]) -> None:
    """Our controller tick vs a Pink differential-IK step on the same states.

    First each Pink backend (daqp, osqp, quadprog, proxqp, qpsolvers' defaults) solves the
    configurations of one run of our controller (:func:`_controller_run`); the fastest that
    solves them all is the baseline. Then a second run times our tick and that backend in
    turn: after each block of ``BLOCK`` ticks, Pink solves that block's configurations (each
    side's loop hot within its block, the machine's drift shared: it drifts by up to 50 %
    within a minute, and timed a minute apart the ratio of the same code read 1.01 to 1.23
    in three runs).
    """
    from pink.exceptions import NoSolutionFound
    from hrp2_description.robot_model import load_pinocchio_model
    _, _, configurations = _controller_run()
    model = load_pinocchio_model()
    best = None
    for solver in ('daqp', 'osqp', 'quadprog', 'proxqp'):
        step = _pink_solver(model, configurations[0], solver)
        pink_samples, failures = [], 0
        for q in configurations[:2500]:
            t0 = time.perf_counter()
            try:
                step(q)
            except NoSolutionFound:
                failures += 1   # (osqp: "solved inaccurate" on some, seen 2026-12-18)
            pink_samples.append(time.perf_counter() - t0)
        entry = _entry(f'pink_diff_ik_{solver}', pink_samples, solver=solver,
                       failures=failures, note='pink.Configuration + solve_ik, CoM + 2 '
                       'feet + posture; alone, on the configurations of a first run')
        print(f'  pink with {solver}: median {entry["median_s"] * 1e3:.3f} ms'
              + (f', no solution in {failures} of {len(pink_samples)} (not a baseline)'
                 if failures else ''), flush=True)
        results.append(entry)
        if not failures and (best is None or entry['median_s'] < best['median_s']):
            best = entry
    if best is None:   # no backend solved every configuration: no baseline
        samples, _, _ = _controller_run()
        results.append(_entry('controller_tick', samples, note='no Pink baseline'))
        return
    step = _pink_solver(model, configurations[0], best['solver'])
    pink_samples, pending = [], []

    def in_turn(q, ours):
        pending.append(q)
        if len(pending) == BLOCK:   # Pink on the configurations of our last block
            for config in pending:
                t0 = time.perf_counter()
                step(config)
                pink_samples.append(time.perf_counter() - t0)
            pending.clear()
        return ours()
    samples, latency, _ = _controller_run(in_turn)
    results.append(_entry('controller_tick', samples, baseline='pink_diff_ik',
                          note='the whole work of a tick: state in -> command out, RMC QP '
                               '(OSQP) + feed-forwards, then prepare_next (the next QP\'s '
                               'matrices); no DDS; weight shift + foot lift, both sides; '
                               f'timed in turn with pink_diff_ik, blocks of {BLOCK} ticks'))
    results.append(_entry('controller_latency', latency, baseline='pink_diff_ik',
                          note='state in -> command out of the same ticks (prepare_next, '
                               'after the command, not counted): the controller\'s part of '
                               'the lockstep tick'))
    results.append(_entry('pink_diff_ik', pink_samples, solver=best['solver'],
                          note='the fastest backend, on the configurations of each block of '
                               'controller_tick just after it'))


def bench_stepover_plan(results: list[dict]) -> None:
    """Planning the paper's 50 x 150 mm step-over from half-sitting (database answer given),
    against one build-and-check attempt of the parameters it settles on; and an easy 100 x
    100 mm box that the first attempt solves."""
    from feasibility_service.database import FeasibilityDatabase
    from hrp2_description.robot_model import half_sitting_q, load_pinocchio_model
    from hrp2_tasks.start_state import start_state_from_configuration
    from stepover_planner.planner import Obstacle, StepOverPlanner
    db = FeasibilityDatabase.load()
    planner = StepOverPlanner()
    planner._reach_table()  # built once per planner (node start), not per request
    start = start_state_from_configuration(half_sitting_q(load_pinocchio_model()))

    def inputs(depth, height):
        return Obstacle(depth, height, 0.6, 0.375 + depth / 2), db.query(depth, height)
    paper = inputs(0.05, 0.15)
    result = planner.plan(*paper, start)
    attempt = _timings(lambda: planner._build(
        paper[0], start, result.step_length, result.obstacle_distance, result.waist_low,
        result.gap_z, result.waist_raise, 'bench', result.waist_height,
        result.waist_takeoff), 7)
    results.append(_entry('stepover_plan_attempt', attempt, baseline=None,
                          note='one build-and-check of the accepted parameters, paper case'))
    results.append(_entry('stepover_plan', _timings(lambda: planner.plan(*paper, start), 7),
                          baseline='stepover_plan_attempt', attempts=result.attempts,
                          note='whole search, paper case 50 x 150 mm'))
    easy = inputs(0.10, 0.10)
    results.append(_entry('stepover_plan_easy', _timings(lambda: planner.plan(*easy, start), 7),
                          baseline='stepover_plan_attempt',
                          attempts=planner.plan(*easy, start).attempts,
                          note='100 x 100 mm box'))


def _task_e2e_wall_per_sim(results: list[dict], name: str, script: str,
                           profile: str = '') -> None:
    """Five runs of a task script with its defaults: wall time / simulated time while the
    task executes (whole graph, lockstep), from each run's report.json; with ``profile``
    (a result name prefix) also the tick profile of the first run's bag."""
    import subprocess
    ratios, walls, profiled = [], [], not profile
    # five: this machine's pace moves by 2x between runs minutes apart (a pivot's three
    # read 0.82, 0.43 and 0.57 on 2026-12-25), so a median of three is one run's draw
    for i in range(E2E_RUNS):
        with tempfile.TemporaryDirectory() as tmp:
            run = subprocess.run([sys.executable, str(Path(__file__).resolve().parent / script),
                                  '--out', tmp], check=False, capture_output=True, text=True,
                                 timeout=900)
            report = json.loads((Path(tmp) / 'report.json').read_text())
            if not profiled:
                try:
                    _tick_profile(results, profile, Path(tmp) / 'bag' / 'bag_0.mcap')
                    profiled = True
                except Exception as exc:  # noqa: BLE001 - the next run's bag is profiled
                    print(f'[bench]   run {i + 1}: no tick profile from its bag ({exc}); '
                          f'its output ends:\n{run.stdout[-1500:]}{run.stderr[-1500:]}',
                          flush=True)
        if report.get('execution_wall_per_sim'):
            ratios.append(report['execution_wall_per_sim'])
            walls.append(report['wall_s'])
        print(f'[bench]   run {i + 1}: {report.get("execution_wall_per_sim")}', flush=True)
    results.append(_entry(name, ratios, baseline=None,
                          unit='wall seconds per simulated second during execution',
                          whole_run_wall_s=walls,
                          note='target <= 0.5 (twice real time), stretch 0.33'))


def _tick_profile(results: list[dict], prefix: str, mcap: Path) -> None:
    """Where the lockstep ticks of a recorded run went (hrp2_bringup.tick_profile): one
    result per part, its table printed and its figure in docs/figures."""
    from hrp2_bringup.tick_profile import format_table, plot, summary, tick_profile
    profile = tick_profile(mcap)
    print(format_table(profile), flush=True)
    figure = Path(__file__).resolve().parent.parent / 'docs' / 'figures' / f'{prefix}.png'
    plot(profile, figure, title=f'{prefix}: critical path of each lockstep tick')
    for part, row in summary(profile).items():
        results.append({'name': f'{prefix}_{part}', 'median_s': row['median_s'],
                        'p99_s': row['p99_s'], 'n': row['n'], 'baseline': None,
                        'mean_s': row['mean_s'], 'figure': str(figure.name)})


def bench_stepover_e2e(results: list[dict]) -> None:
    """scripts/stepover.py on the paper case (see :func:`_task_e2e_wall_per_sim`), and the
    tick profile of its first run."""
    _task_e2e_wall_per_sim(results, 'stepover_e2e_wall_per_sim', 'stepover.py',
                           profile='tick_profile')


def bench_pivot_plan(results: list[dict]) -> None:
    """Planning the paper's pivot (two sequences, open loop, grasp IK cached as in the node)
    against planning one sequence piece (what the node plans between sequences)."""
    from hrp2_description.robot_model import half_sitting_q, load_pinocchio_model
    from hrp2_tasks.start_state import start_state_from_configuration
    from pivot_manager.pivot_geometry import Box
    from pivot_manager.pivot_plan import PivotParameters, PivotPlanner
    planner = PivotPlanner()
    start = start_state_from_configuration(half_sitting_q(load_pinocchio_model()))
    box = Box.flat(0.35, 0.20, 1.20, 0.32, 0.0, 0.0)
    params = PivotParameters()
    planner.plan(box, start, params)   # grasp IK, cached per box position (node: per request)

    def one_piece():
        _, state = planner.begin(box, start, params, 'bench')
        planner.sequence(state, box, 'bench-seq')
    results.append(_entry('pivot_sequence_piece', _timings(one_piece, 7), baseline=None,
                          note='grasp piece + one sequence piece'))
    results.append(_entry('pivot_plan', _timings(lambda: planner.plan(box, start, params), 7),
                          baseline='pivot_sequence_piece',
                          note='whole paper task open loop (dry run)'))


def bench_pivot_e2e(results: list[dict]) -> None:
    """scripts/pivot.py with the paper's values: two sequences and the robot motion phase
    (see :func:`_task_e2e_wall_per_sim`)."""
    _task_e2e_wall_per_sim(results, 'pivot_e2e_wall_per_sim', 'pivot.py',
                           profile='pivot_tick_profile')


def _read_with_mcap_ros2(mcap: Path, topics) -> dict:
    """topic -> messages decoded by mcap_ros2 (the GC off while they pile up)."""
    from mcap_ros2.reader import read_ros2_messages

    from hrp2_tasks.cdr_decoding import collector_paused
    out: dict = {t: [] for t in topics}
    with collector_paused():
        for m in read_ros2_messages(str(mcap), topics=list(topics)):
            out[m.channel.topic].append(m.ros_msg)
    return out


def bench_replay(results: list[dict]) -> None:
    """scripts/replay.py on a paper step-over bag recorded here: --check's re-derivation
    against just decoding the bag; republishing rate, measured against requested (a
    subscriber in this process counts /joint_states of a 4 s window)."""
    import subprocess

    from hrp2_bringup.bag_replay import bag_info, raw_messages
    from hrp2_bringup.graph import Graph
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from stepover_planner.report import TOPICS as STEPOVER_TOPICS
    from stepover_planner.report import measure, read_bag
    scripts = Path(__file__).resolve().parent
    with tempfile.TemporaryDirectory() as tmp:
        run = Path(tmp) / 'run'
        subprocess.run([sys.executable, str(scripts / 'stepover.py'), '--out', str(run)],
                       check=False, capture_output=True, timeout=900)
        mcap = run / 'bag' / 'bag_0.mcap'
        results.append(_entry('bag_read_mcap_ros2_s', _timings(
            lambda: _read_with_mcap_ros2(mcap, STEPOVER_TOPICS), 5),
            note="the topics --check uses, paper step-over bag: mcap_ros2's reader and "
                 "decoder, the cyclic GC off as in read_topics (its best here)"))
        results.append(_entry('replay_bag_read_s', _timings(lambda: read_bag(mcap), 5),
                              baseline='bag_read_mcap_ros2_s',
                              note='the same topics with read_topics (decoders compiled per '
                                   'schema, hrp2_tasks.cdr_decoding)'))
        results.append(_entry('replay_check_s', _timings(lambda: measure(read_bag(mcap)), 3),
                              baseline='replay_bag_read_s',
                              note='--check: every number re-derived, paper step-over bag'))
        info = bag_info(mcap)
        # 4 s from 10 s into the bag, earlier when the bag is shorter (a faster graph's)
        window = 4.0
        offset_s = max(0.0, min(10.0, (info.end_ns - info.start_ns) * 1e-9 - window - 1.0))
        start = info.start_ns + int(offset_s * 1e9)
        expected = sum(1 for _ in raw_messages(mcap, ['/joint_states'], start,
                                               start + int(window * 1e9)))
        rates = {}
        with Graph(Path(tmp) / 'logs', use_sim_time=False) as graph:
            got: list = []
            graph.node.create_subscription(JointState, '/joint_states', got.append, QoSProfile(
                depth=5000, reliability=ReliabilityPolicy.RELIABLE))
            for rate in (1.0, 2.0, 4.0, 8.0, 16.0, 32.0):
                got.clear()
                replay = subprocess.Popen(
                    [sys.executable, str(scripts / 'replay.py'), str(run), '--start',
                     str(offset_s), '--end', str(offset_s + window), '--rate', str(rate),
                     # 4 s to discover this process: with 2, a whole rate's window was lost
                     # now and then (0 of 1541, 0 of 2624 received; never two in a row)
                     '--delay', '4'],
                    env=graph.env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                while replay.poll() is None:
                    graph.spin_until(lambda: False, timeout_s=0.1)
                graph.spin_until(lambda: False, timeout_s=1.0)
                output = replay.communicate()[0]
                achieved = [float(line.rsplit('(x', 1)[1].split(',')[0]) for line in
                            output.splitlines() if line.startswith('replay: published')]
                rates[rate] = {'achieved': achieved[0] if achieved else None,
                               'received': len(got), 'expected': expected}
                print(f'[bench]   x{rate:g}: achieved x{rates[rate]["achieved"]}, '
                      f'{len(got)} of {expected} /joint_states received', flush=True)
        lossless = [r for r, v in rates.items() if v['received'] == expected and v['achieved']
                    and abs(v['achieved'] / r - 1.0) <= 0.05]
        one = rates[1.0]
        results.append({'name': 'replay_rate_accuracy', 'median_s': None, 'p99_s': None,
                        'n': len(rates), 'baseline': None,
                        'rate_1_achieved': one['achieved'],
                        'rate_1_error': (one['achieved'] - 1.0) if one['achieved'] else None,
                        'fastest_lossless_rate': max(lossless) if lossless else None,
                        'per_rate': {str(k): v for k, v in rates.items()},
                        'note': 'lossless: every /joint_states of the window received and '
                                'the achieved rate within 5 % of the requested'})


BENCHMARKS: dict[str, Callable[[list[dict]], None]] = {
    'recorder_msgs_per_s': bench_recorder,
    'mj_step_raw': bench_sim,
    'sim_bridge_step': bench_sim,
    'feasibility_db_build': bench_feasibility_build,
    'feasibility_check_rtt': bench_feasibility_rtt,
    'controller_tick': bench_controller,
    'pink_diff_ik': bench_controller,
    'stepover_plan': bench_stepover_plan,
    'stepover_e2e_wall_per_sim': bench_stepover_e2e,
    'tick_profile': bench_stepover_e2e,
    'pivot_plan': bench_pivot_plan,
    'replay_check_s': bench_replay,
    'replay_bag_read_s': bench_replay,
    'replay_rate_accuracy': bench_replay,
    'pivot_e2e_wall_per_sim': bench_pivot_e2e,
}


def machine_info() -> dict:
    """Facts about this machine for the report."""
    return {'platform': platform.platform(), 'python': platform.python_version(),
            'cpus': os.cpu_count(), 'processor': platform.processor() or platform.machine()}


def main() -> None:
    """CLI entry point."""
    if len(sys.argv) >= 4 and sys.argv[1] == '--_load-publisher':
        _load_publisher(float(sys.argv[2]), float(sys.argv[3]))
        return
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default='bench.json', help='JSON file to write [bench.json]')
    parser.add_argument('--only', default='',
                        help=f'comma-separated subset of: {", ".join(BENCHMARKS)}')
    args = parser.parse_args()
    only = [n for n in args.only.split(',') if n]
    unknown = [n for n in only if n not in BENCHMARKS]
    if unknown:
        parser.error(f'unknown benchmark(s) {unknown}; valid: {", ".join(BENCHMARKS)}')
    project_env.ensure()
    results: list[dict] = []
    done: set = set()
    for name, fn in BENCHMARKS.items():
        if (only and name not in only) or fn in done:
            continue  # one function may produce several results (a baseline and its peer)
        done.add(fn)
        print(f'[bench] {name}', flush=True)
        fn(results)
    by_name = {r['name']: r for r in results}
    for r in results:
        base = by_name.get(r.get('baseline') or '')
        if base and base.get('median_s') and r.get('median_s'):
            r['ratio'] = r['median_s'] / base['median_s']
    out = Path(args.out)
    out.write_text(json.dumps({'machine': machine_info(), 'results': results}, indent=2))
    print(json.dumps(results, indent=2))
    print(f'wrote {out}')


if __name__ == '__main__':
    main()
