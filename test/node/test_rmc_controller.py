"""rmc_controller and sim_bridge as real processes: stance, weight shift and foot lift,
box squeeze with impedance, refused plans."""

import numpy as np
import pinocchio as pin
import pytest
from hrp2_bringup.graph import NodeSpec
from hrp2_interfaces.msg import ContactArray, WbcState
from hrp2_interfaces.srv import ExecutePlan
from nav_msgs.msg import Odometry
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.robot_model import configuration, load_pinocchio_model
from hrp2_tasks.plan import plan_to_msg
from hrp2_tasks.plan_builder import weight_shift_and_lift
from rmc_controller.wbc import WholeBodyController

# deep queues: the test process must not drop 200 Hz states while it is busy (seen under load)
QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)


def bridge(scenario='stand', **params):
    return NodeSpec('hrp2_sim_bridge', 'sim_bridge', parameters={'scenario': scenario, **params},
                    wait_for_topics=('/joint_states',), wait_for_services=('/sim/reset',))


CONTROLLER = NodeSpec('rmc_controller', 'rmc_controller', wait_for_services=('/wbc/execute',),
                      wait_for_topics=('/joint_commands',))


class Recorder:
    """Collects controller state, ground truth and contacts in the test process."""

    def __init__(self, graph):
        self.wbc, self.odom, self.joints, self.contacts = [], [], [], []
        graph.collect(WbcState, '/wbc/state', self.wbc)
        graph.collect(Odometry, '/odom', self.odom)
        graph.collect(JointState, '/joint_states', self.joints)
        graph.collect(ContactArray, '/sim/contacts', self.contacts)

    @property
    def time(self):
        return self.wbc[-1].header.stamp.sec + self.wbc[-1].header.stamp.nanosec * 1e-9 \
            if self.wbc else -1.0


def _start(graph, scenario='stand', **params):
    """sim_bridge + rmc_controller processes and a Recorder; returns (recorder, processes)."""
    sim, controller = graph.start_all([bridge(scenario, **params), CONTROLLER])
    return Recorder(graph), sim, controller


def _initial_poses():
    wbc = WholeBodyController()
    wbc.update_kinematics()
    return {n: pin.SE3ToXYZQUAT(wbc.frame_pose(n)) for n in
            ('l_sole', 'r_sole', 'base_link', 'l_gripper', 'r_gripper')}, wbc


def _com_reference(rec):
    last = rec.wbc[-1].com_reference
    return np.array([last.x, last.y, last.z])


def _plan_start(graph, rec, plan):
    """Where the plan really started, from the controller's own states: this process may
    lag behind the lockstep graph, so its newest message is not "now" (a window taken from
    it included the palms' approach and read 21.6 N; a sole error against a plan shifted by
    the lag read 8.9 mm in CI)."""
    assert graph.spin_until(lambda: any(s.task_id == plan.task_id for s in rec.wbc), 60)
    first = next(s for s in rec.wbc if s.task_id == plan.task_id)
    return (first.header.stamp.sec + first.header.stamp.nanosec * 1e-9
            - first.plan_progress * plan.duration)


def _wait(graph, rec, seconds, timeout=180):
    """Spin until the controller state reached ``seconds`` and every stream has data."""
    assert graph.spin_until(lambda: rec.time >= seconds and rec.joints and rec.odom,
                            timeout_s=timeout), rec.time


def test_stands_ten_seconds(graph):
    rec, _, _ = _start(graph)
    _wait(graph, rec, 10.0)
    first, last = rec.odom[0].pose.pose.position, rec.odom[-1].pose.pose.position
    drift = np.linalg.norm([last.x - first.x, last.y - first.y, last.z - first.z])
    assert drift < 0.005, drift
    late = [s for s in rec.wbc if s.header.stamp.sec >= 2]
    polygon = np.array([[p.x, p.y] for p in late[-1].support_polygon])
    from hrp2_tasks.balance import polygon_centre
    centre = polygon_centre(polygon)
    worst = max(np.linalg.norm([s.com.x - centre[0], s.com.y - centre[1]]) for s in late)
    assert worst < 0.005, worst
    assert all(s.qp_status == 'solved' for s in rec.wbc)


def _measured_sole(model, data, msg_joints, msg_odom, frame):
    idx = {n: i for i, n in enumerate(msg_joints.name)}
    q = configuration(model, [msg_joints.position[idx[n]] for n in JOINT_NAMES],
                      [msg_odom.pose.pose.position.x, msg_odom.pose.pose.position.y,
                       msg_odom.pose.pose.position.z],
                      [msg_odom.pose.pose.orientation.x, msg_odom.pose.pose.orientation.y,
                       msg_odom.pose.pose.orientation.z, msg_odom.pose.pose.orientation.w])
    pin.framesForwardKinematics(model, data, q)
    return data.oMf[model.getFrameId(frame)].translation.copy()


def test_weight_shift_and_foot_lift_both_sides(graph):
    rec, _, _ = _start(graph)
    _wait(graph, rec, 1.0)
    poses, wbc = _initial_poses()
    model = load_pinocchio_model()
    data = model.createData()
    com_ref = _com_reference(rec)
    results = {}
    for stance in ('left', 'right'):
        plan = weight_shift_and_lift(com_ref, poses['l_sole'], poses['r_sole'],
                                     poses['base_link'], stance=stance, task_id=stance)
        n_before = len(rec.wbc)
        resp = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(plan=plan_to_msg(plan)))
        assert resp.accepted, resp.message
        start = _plan_start(graph, rec, plan)
        _wait(graph, rec, start + plan.duration + 0.5)
        states = [s for s in rec.wbc[n_before:] if s.task_id == stance]
        # the plan ran from its start to its end; this process may lose some of the states
        # it collects when it lags (a loaded clean clone kept 1295 of 1601)
        assert len(states) > 0.5 * plan.n, len(states)
        assert states[0].plan_progress < 0.05 and states[-1].plan_progress > 0.95
        margin = min(s.com_margin for s in states)
        # sole tracking: ground truth (joint states + odom) vs the plan, swing foot
        swing = 'r_sole' if stance == 'left' else 'l_sole'
        planned = plan.right_foot if stance == 'left' else plan.left_foot
        odom = {(o.header.stamp.sec, o.header.stamp.nanosec): o for o in rec.odom}
        errors = []
        for js in rec.joints:
            t = js.header.stamp.sec + js.header.stamp.nanosec * 1e-9
            key = (js.header.stamp.sec, js.header.stamp.nanosec)
            if start <= t <= start + plan.duration and key in odom:
                k = plan.sample(t - start)
                errors.append(np.linalg.norm(_measured_sole(model, data, js, odom[key], swing)
                                             - planned[k][:3]))
        lifted = max(_measured_sole(model, data, js, odom[(js.header.stamp.sec,
                     js.header.stamp.nanosec)], swing)[2] for js in rec.joints[-900:]
                     if (js.header.stamp.sec, js.header.stamp.nanosec) in odom)
        results[stance] = (margin, max(errors), lifted)
        assert margin >= 0.01, (stance, margin)
        assert max(errors) < 0.005, (stance, max(errors))
        assert lifted > 0.045, (stance, lifted)
        com_ref = np.array([states[-1].com_reference.x, states[-1].com_reference.y,
                            states[-1].com_reference.z])
    assert rec.odom[-1].pose.pose.position.z > 0.6  # no fall
    assert not [c for m in rec.contacts for c in m.contacts if c.kind == 'robot_floor']
    print('margins / max sole error / lift height:', results)


def test_bad_plans_are_refused_and_nothing_moves(graph):
    rec, _, _ = _start(graph)
    _wait(graph, rec, 0.5)
    poses, _ = _initial_poses()
    com_ref = _com_reference(rec)
    good = weight_shift_and_lift(com_ref, poses['l_sole'], poses['r_sole'], poses['base_link'])
    cases = {}
    msg = plan_to_msg(good)
    msg.com[10 * 3] = float('nan')               # sample 10's x
    cases['NaN'] = (msg, 'NaN')
    msg = plan_to_msg(good)
    msg.support = msg.support[:-3]
    cases['lengths'] = (msg, 'support has')
    far = weight_shift_and_lift(com_ref, poses['l_sole'], poses['r_sole'], poses['base_link'])
    # the swing foot moved 0.8 m ahead over 1 s and back (0.8 m/s, within the speed limit):
    # beyond the leg's reach
    ramp = np.clip(np.minimum(np.arange(far.n) - 500, 1100 - np.arange(far.n)) / 200.0, 0, 1)
    far.right_foot[:, 0] += 0.8 * ramp
    cases['unreachable'] = (plan_to_msg(far), 'unreachable')
    shifted = weight_shift_and_lift(com_ref + [0.2, 0.0, 0.0], poses['l_sole'],
                                    poses['r_sole'], poses['base_link'])
    cases['start'] = (plan_to_msg(shifted), 'from the current reference')
    # hand and impedance arrays that do not come together (these used to kill the node)
    hands = weight_shift_and_lift(com_ref, poses['l_sole'], poses['r_sole'], poses['base_link'])
    n = len(hands.com)
    hands.left_hand = np.tile(poses['l_gripper'], (n, 1))
    hands.right_hand = np.tile(poses['r_gripper'], (n, 1))
    hands.hands_active = np.ones(n, bool)
    msg = plan_to_msg(hands)
    msg.hands_active = []
    cases['hands_active empty'] = (msg, 'hands_active empty')
    msg = plan_to_msg(hands)
    msg.right_hand = []
    cases['right hand empty'] = (msg, 'right_hand empty')
    hands.impedance_enabled = np.ones(n, bool)
    hands.impedance_force = np.full(n, 25.0)
    hands.impedance_mass = np.full(n, 10.0)
    hands.impedance_damping = np.full(n, 300.0)
    msg = plan_to_msg(hands)
    msg.impedance_mass = []
    cases['impedance mass empty'] = (msg, 'impedance_mass empty')
    before = np.array(rec.joints[-1].position)
    for name, (msg, words) in cases.items():
        resp = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(plan=msg))
        assert not resp.accepted, name
        assert words in resp.message, (name, resp.message)
    _wait(graph, rec, rec.time + 1.0)
    after = np.array(rec.joints[-1].position)
    assert np.max(np.abs(after - before)) < 0.01
    assert all(s.task_id == '' for s in rec.wbc[-100:])


def test_both_hands_squeeze_a_fixed_box_at_25_newtons(graph):
    from geometry_msgs.msg import WrenchStamped
    from hrp2_description.mujoco_scene import ObjectSpec
    from hrp2_tasks.balance import polygon_centre
    from hrp2_tasks.plan_builder import grasp_poses, reach_and_squeeze
    rec, _, _ = _start(graph, 'pivot', object_fixed=True)
    forces = {'l': [], 'r': []}
    for side, sign in (('l', 1.0), ('r', -1.0)):
        graph.collect(
            WrenchStamped, f'/ft/{side}_wrist',
            lambda m, s=side, g=sign: forces[s].append(
                (m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, g * m.wrench.force.y)))
    _wait(graph, rec, 0.5)
    poses, _ = _initial_poses()
    box = ObjectSpec()
    left, right = grasp_poses(box.x, box.width, 0.62)
    com_ref = _com_reference(rec)
    plan = reach_and_squeeze(com_ref, poses['l_sole'], poses['r_sole'], poses['base_link'],
                             poses['l_gripper'], poses['r_gripper'], left, right,
                             squeeze_s=4.0, force=25.0)
    resp = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(plan=plan_to_msg(plan)))
    assert resp.accepted, resp.message
    start = _plan_start(graph, rec, plan)
    squeeze_start = start + plan.phase.index('squeeze') * plan.dt
    _wait(graph, rec, start + plan.duration)
    results = {}
    for side in 'lr':
        window = [f for t, f in forces[side] if squeeze_start + 1.0 <= t <= start + plan.duration]
        results[side] = float(np.mean(window))
        assert abs(results[side] - 25.0) <= 2.0, (side, results[side])
    late = [s for s in rec.wbc if squeeze_start + 1.0 <= s.header.stamp.sec
            + s.header.stamp.nanosec * 1e-9 <= start + plan.duration]
    offsets = []
    for s in late:
        centre = polygon_centre(np.array([[p.x, p.y] for p in s.support_polygon]))
        offsets.append(np.linalg.norm([s.static_balancing_point.x - centre[0],
                                       s.static_balancing_point.y - centre[1]]))
    print('mean grip forces', results, 'max SBP offset', max(offsets),
          'mean', float(np.mean(offsets)))
    assert max(offsets) < 0.01, max(offsets)


def test_plan_aborts_when_state_messages_stop(graph):
    rec, sim, controller = _start(graph)
    _wait(graph, rec, 0.5)
    poses, _ = _initial_poses()
    plan = weight_shift_and_lift(_com_reference(rec), poses['l_sole'], poses['r_sole'],
                                 poses['base_link'])
    resp = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(plan=plan_to_msg(plan)))
    assert resp.accepted
    _wait(graph, rec, rec.time + 0.5)
    graph.stop_process(sim)  # the state stream ends mid-plan
    graph.spin_until(lambda: 'state messages stopped' in controller.stderr_tail(), 10.0)
    assert 'state messages stopped' in controller.stderr_tail()
    assert controller.alive


def test_a_sim_reset_restarts_the_controller(graph):
    """After /sim/reset (the sim's clock back to 0, the robot in half-sitting) the controller
    starts over: /wbc/state flows again from t = 0 and a new plan runs to its end."""
    from hrp2_interfaces.srv import ResetSim
    rec, _, _ = _start(graph)
    _wait(graph, rec, 1.0)
    poses, _ = _initial_poses()
    plan = weight_shift_and_lift(_com_reference(rec), poses['l_sole'], poses['r_sole'],
                                 poses['base_link'], task_id='before')
    assert graph.call(ExecutePlan, '/wbc/execute',
                      ExecutePlan.Request(plan=plan_to_msg(plan))).accepted
    _wait(graph, rec, rec.time + 1.0)                     # mid-plan
    assert graph.call(ResetSim, '/sim/reset', ResetSim.Request(scenario='stand')).success
    n_before = len(rec.wbc)
    assert graph.spin_until(lambda: any(s.header.stamp.sec == 0 and s.header.stamp.nanosec
                                        > 0 for s in rec.wbc[n_before:]), timeout_s=60)
    after = rec.wbc[n_before:]
    fresh = [s for s in after if s.header.stamp.sec == 0]
    assert fresh and all(s.task_id == '' for s in fresh)  # the old plan is gone
    t0 = rec.time
    _wait(graph, rec, t0 + 0.5)
    plan = weight_shift_and_lift(_com_reference(rec), poses['l_sole'], poses['r_sole'],
                                 poses['base_link'], task_id='after')
    resp = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(plan=plan_to_msg(plan)))
    assert resp.accepted, resp.message
    start = _plan_start(graph, rec, plan)
    _wait(graph, rec, start + plan.duration + 0.2)
    ran = [s for s in rec.wbc if s.task_id == 'after']
    assert len(ran) > 0.9 * plan.n
    assert min(s.com_margin for s in ran) > 0.01
    assert rec.odom[-1].pose.pose.position.z > 0.6        # standing


def test_the_first_command_waits_for_every_command_subscriber(graph):
    """With command_subscribers 2 the controller sends nothing (the sim does not step) until
    a second /joint_commands subscriber is matched, and that one gets the t = 0 command: a
    recorder that joins late loses nothing (CI lost the first second of commands)."""
    graph.start(bridge())
    graph.start(NodeSpec('rmc_controller', 'rmc_controller',
                         wait_for_services=('/wbc/execute',),
                         wait_for_topics=('/joint_commands',),
                         parameters={'command_subscribers': 2}))
    rec = Recorder(graph)
    graph.spin_until(lambda: False, timeout_s=3.0)
    assert rec.odom, 'the sim publishes its t = 0 state while it waits'
    assert all(m.header.stamp.sec == 0 and m.header.stamp.nanosec == 0 for m in rec.odom)
    assert not rec.wbc
    commands = []
    graph.collect(JointState, '/joint_commands', commands)
    assert graph.spin_until(lambda: rec.time >= 1.0, timeout_s=60), rec.time
    assert commands[0].header.stamp.sec == 0 and commands[0].header.stamp.nanosec == 0


def test_a_malformed_robot_state_is_ignored_not_fatal(graph):
    """/sim/robot_state with missing frames or mismatched arrays (someone else's publisher)
    is logged and skipped; the controller keeps running and answers a good one."""
    from geometry_msgs.msg import Wrench
    from hrp2_interfaces.msg import RobotState
    from hrp2_description.robot_model import half_sitting_joint_positions
    controller = graph.start(CONTROLLER)
    pub = graph.node.create_publisher(RobotState, '/sim/robot_state', QOS)
    commands = []
    graph.collect(JointState, '/joint_commands', commands)
    assert graph.spin_until(lambda: pub.get_subscription_count() > 0, timeout_s=30)
    good = RobotState(joint_names=list(JOINT_NAMES),
                      joint_positions=[float(v) for v in half_sitting_joint_positions()],
                      joint_velocities=[0.0] * len(JOINT_NAMES),
                      wrench_frames=['l_ankle', 'r_ankle', 'l_wrist', 'r_wrist'],
                      wrenches=[Wrench() for _ in range(4)])
    good.base_pose.position.z = 0.6
    bad = [RobotState(joint_names=list(JOINT_NAMES)),                       # no positions
           RobotState(joint_names=['x'], joint_positions=[0.0])]            # unknown joints
    no_wrists = RobotState(joint_names=good.joint_names, joint_positions=good.joint_positions,
                           wrench_frames=['l_ankle'], wrenches=[Wrench()])
    for k, msg in enumerate([*bad, no_wrists]):
        msg.header.stamp.nanosec = 5_000_000 * (k + 1)
        pub.publish(msg)
        graph.spin_until(lambda: False, timeout_s=0.3)
    assert graph.spin_until(lambda: 'ignored' in controller.stderr_tail(), timeout_s=10)
    assert controller.alive and not commands
    good.header.stamp.nanosec = 50_000_000
    pub.publish(good)
    assert graph.spin_until(lambda: commands, timeout_s=10), controller.stderr_tail()
    assert commands[0].header.stamp.nanosec == 50_000_000 and controller.alive


@pytest.mark.wall_clock
def test_a_long_plan_is_checked_off_the_control_path(graph):
    """Issue #12 item 4: a plan's arrays are flat (a 9200-sample plan decodes in 4 ms; as
    Point[]/Pose[] it took 0.26 s on the executor, 0.38 s with hands) and /wbc/execute checks
    it on a thread of its own while the controller keeps ticking. A 46 s plan (longer than
    any the task planners make) is accepted while the sim runs its lockstep with a 0.2 s
    timeout (the default is 0.5 s): not one tick is missed."""
    from hrp2_interfaces.msg import SimStatus
    statuses = []
    graph.node.create_subscription(SimStatus, '/sim/status', statuses.append, QOS)
    rec, _, _ = _start(graph, lockstep_timeout_s=0.2)
    _wait(graph, rec, 1.0)
    assert graph.spin_until(lambda: statuses, timeout_s=10)
    poses, _ = _initial_poses()
    plan = weight_shift_and_lift(_com_reference(rec), poses['l_sole'], poses['r_sole'],
                                 poses['base_link'], hold_s=40.0, task_id='long')
    assert plan.n > 9000
    before = statuses[-1].lockstep_misses
    resp = graph.call(ExecutePlan, '/wbc/execute', ExecutePlan.Request(plan=plan_to_msg(plan)))
    assert resp.accepted, resp.message
    _plan_start(graph, rec, plan)
    _wait(graph, rec, rec.time + 1.0)
    n = len(statuses)
    assert graph.spin_until(lambda: len(statuses) > n, timeout_s=10)
    assert statuses[-1].lockstep_misses == before, (before, statuses[-1].lockstep_misses)
