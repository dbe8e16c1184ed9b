"""The messages the bridge and the controller serialize and read themselves are rclpy's.

``hrp2_description.wire`` writes the CDR of the per-tick state topics itself (and reads
``/sim/robot_state`` in the controller); a wrong offset
or alignment would hand every subscriber garbage (or a message that does not decode), so
each layout is compared with ``rclpy.serialization.serialize_message`` of the same message
built field by field: decoded, the same message (not the same bytes: rclpy leaves its
alignment padding uninitialised, 'odom_frame' came out padded with an 's', and may end its
buffer with unused bytes). The bridge's own publishing is checked against the simulation's numbers topic by
topic, and the reader against messages rclpy serialized.
"""

import math

import numpy as np
import pytest
import rclpy
from hrp2_interfaces.msg import Contact, ContactArray, RobotState
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from hrp2_description.wire import (
    FixedLayout, LayoutError, contact_array_bytes, set_array, set_point, set_pose)


def _assert_same_message(ours: bytes, msg) -> None:
    theirs = serialize_message(msg)
    # rclpy's buffer may end in a few unused bytes: its size estimate counts the alignment
    # of empty float64[] that the serializer then does not write (8 bytes for a WbcState
    # with two empty ones)
    assert len(theirs) - 8 <= len(ours) <= len(theirs)
    assert deserialize_message(ours, type(msg)) == msg
    assert deserialize_message(theirs, type(msg)) == msg


def _contact(rng, names):
    return Contact(geom1=names[0], geom2=names[1], body1=names[2], body2=names[3],
                   kind=names[4], position=_point(rng.normal(size=3)),
                   distance=float(rng.normal()), normal_force=float(rng.normal()))


def _point(v):
    from geometry_msgs.msg import Point
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


@pytest.mark.parametrize('count', [0, 1, 2, 7])
def test_contact_array_matches_rclpy(count):
    """Names of every length modulo 4 (each changes the padding before the numbers), the
    empty name, a non-ASCII one, several frame ids."""
    rng = np.random.default_rng(count)
    pool = ['', 'a', 'ab', 'abc', 'abcd', 'l_sole_collision', 'floor', 'sole_floor', 'bö',
            'r_shank_collision_x']
    for frame in ('world', '', 'odom_frame'):
        names = [tuple(pool[k] for k in rng.integers(0, len(pool), 5)) for _ in range(count)]
        msg = ContactArray(contacts=[_contact(rng, n) for n in names])
        msg.header.frame_id = frame
        msg.header.stamp.sec, msg.header.stamp.nanosec = 12345, 678_000_000
        ours = contact_array_bytes(12345, 678_000_000, frame, [
            ((c.geom1, c.geom2, c.body1, c.body2, c.kind),
             (c.position.x, c.position.y, c.position.z, c.distance, c.normal_force))
            for c in msg.contacts])
        _assert_same_message(ours, msg)


def test_fixed_layout_matches_rclpy_after_every_write():
    rng = np.random.default_rng(3)
    template = JointState(name=['a', 'bb', 'ccc'])
    template.header.frame_id = 'world'
    wire = FixedLayout(template, {'position': (3, set_array('position')),
                                  'velocity': (3, set_array('velocity'))})
    v = np.zeros(3)
    for i in range(6):
        p = rng.normal(size=3)
        if i % 2:          # every other write leaves the velocity as it was
            blob = wire.filled(7, 999_999_999 - i, position=p)
        else:
            v = rng.normal(size=3)
            blob = wire.filled(7, 999_999_999 - i, position=p, velocity=v)
        expected = JointState(name=['a', 'bb', 'ccc'], position=p.tolist(), velocity=v.tolist())
        expected.header.frame_id = 'world'
        expected.header.stamp.sec, expected.header.stamp.nanosec = 7, 999_999_999 - i
        _assert_same_message(blob, expected)


def test_fixed_layout_refuses_a_slot_it_cannot_find():
    """A setter that writes nothing (a wrong path) leaves no sentinel to find."""
    with pytest.raises(LayoutError, match='twist'):
        FixedLayout(Odometry(), {'twist': (3, lambda msg, v: None)})


class _Capture:
    """Stands in for a publisher: keeps what the bridge publishes."""

    def __init__(self):
        self.sent = []

    def publish(self, msg):
        self.sent.append(msg)


def test_the_bridge_publishes_the_simulation_numbers():
    """Every state topic of one tick, decoded, carries the numbers of the SimState (pivot
    scene: the box pose and hand contacts too)."""
    from geometry_msgs.msg import PoseStamped, WrenchStamped
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu

    from hrp2_description.quaternion import quat_xyzw_to_matrix
    from hrp2_sim_bridge.sim_bridge_node import SimBridge
    rclpy.init(args=['test', '--ros-args', '-p', 'scenario:=pivot', '-p', 'lockstep:=false'])
    try:
        node = SimBridge(start_loop=False)
        for _ in range(40):
            node.sim.step()
        s = node.sim.state()
        topics = {'robot_state': 'pub_robot_state', 'joints': 'pub_joints', 'odom': 'pub_odom',
                  'clock': 'pub_clock', 'imu': 'pub_imu', 'object': 'pub_object',
                  'contacts': 'pub_contacts'}
        captured = {key: _Capture() for key in topics}
        for key, attr in topics.items():
            setattr(node, attr, captured[key])
        node.pub_ft = {name: _Capture() for name in node.pub_ft}
        node.publish_state(s)
        node.destroy_node()
    finally:
        rclpy.try_shutdown()

    def one(capture, msg_type):
        assert len(capture.sent) == 1 and isinstance(capture.sent[0], bytes)
        return deserialize_message(capture.sent[0], msg_type)
    stamp = (int(math.floor(s.time)), int(round((s.time - math.floor(s.time)) * 1e9)))
    rs = one(captured['robot_state'], RobotState)
    assert (rs.header.stamp.sec, rs.header.stamp.nanosec) == stamp
    assert np.array_equal(rs.joint_positions, s.joint_positions)
    assert np.array_equal(rs.joint_velocities, s.joint_velocities)
    p, o = rs.base_pose.position, rs.base_pose.orientation
    assert np.array_equal([p.x, p.y, p.z, o.x, o.y, o.z, o.w],
                          np.concatenate((s.base_position, s.base_quat_xyzw)))
    assert list(rs.wrench_frames) == list(s.wrenches)
    for w, (name, expected) in zip(rs.wrenches, s.wrenches.items()):
        assert np.array_equal([w.force.x, w.force.y, w.force.z], expected.force)
        assert np.array_equal([w.torque.x, w.torque.y, w.torque.z], expected.torque)
        ft = one(node.pub_ft[name], WrenchStamped)
        assert ft.header.frame_id == name and ft.wrench == w
    js = one(captured['joints'], JointState)
    assert np.array_equal(js.effort, s.joint_efforts) and np.array_equal(js.position,
                                                                        s.joint_positions)
    od = one(captured['odom'], Odometry)
    assert od.pose.pose == rs.base_pose and od.child_frame_id == 'base_link'
    linear = quat_xyzw_to_matrix(s.base_quat_xyzw).T @ s.base_linear_velocity
    t = od.twist.twist
    assert np.allclose([t.linear.x, t.linear.y, t.linear.z], linear, rtol=0, atol=1e-15)
    assert np.array_equal([t.angular.x, t.angular.y, t.angular.z], s.base_angular_velocity)
    clock = one(captured['clock'], Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == stamp
    imu = one(captured['imu'], Imu)
    assert np.array_equal([imu.angular_velocity.x, imu.angular_velocity.y,
                           imu.angular_velocity.z], s.imu_gyro)
    box = one(captured['object'], PoseStamped).pose
    assert np.array_equal([box.position.x, box.position.y, box.position.z],
                          s.object_pose[0])
    contacts = one(captured['contacts'], ContactArray).contacts
    assert len(contacts) == len(s.contacts) > 0
    for got, c in zip(contacts, s.contacts):
        assert (got.geom1, got.geom2, got.body1, got.body2, got.kind) == (
            c.geom1, c.geom2, c.body1, c.body2, c.kind)
        assert got.normal_force == c.normal_force and got.position.z == c.position[2]


@pytest.mark.parametrize('names', [('a',), ('ab', 'abc', 'abcd', 'abcde'), tuple(
    f'joint_{i}' for i in range(30)), ()])
def test_robot_state_reader_matches_rclpy(names):
    """Every name length modulo 4 and the empty arrays shift the alignment of what follows."""
    from geometry_msgs.msg import Wrench
    from hrp2_description.wire import read_robot_state
    rng = np.random.default_rng(len(names))
    frames = ('l_ankle', 'r_ankle', 'l_wrist', 'rr')[:len(names) % 5]
    msg = RobotState(joint_names=list(names), joint_positions=rng.normal(size=len(names)).tolist(),
                     joint_velocities=rng.normal(size=len(names)).tolist(),
                     wrench_frames=list(frames), wrenches=[Wrench() for _ in frames])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 42, 5_000_000
    msg.header.frame_id = 'wor'
    pose = rng.normal(size=7)
    set_pose('base_pose')(msg, pose)
    wrenches = rng.normal(size=(len(frames), 6))
    for w, v in zip(msg.wrenches, wrenches):
        set_point('force')(w, v[:3])
        set_point('torque')(w, v[3:])
    view = read_robot_state(serialize_message(msg))
    assert (view.sec, view.nanosec) == (42, 5_000_000)
    assert view.joint_names == names and view.wrench_frames == frames
    assert np.array_equal(view.joint_positions, msg.joint_positions)
    assert np.array_equal(view.joint_velocities, msg.joint_velocities)
    assert np.array_equal(view.base_pose, pose)
    assert np.array_equal(view.wrenches, wrenches.reshape(-1, 6))


def test_robot_state_reader_tells_apart_names_it_has_seen():
    """Known name blocks are recognised by their bytes: name sets that share a prefix, a
    length or all but one letter, more of them than the reader keeps, read in turn."""
    from hrp2_description.wire import RECENT_STRING_BLOCKS, read_robot_state
    sets = [('a', 'b'), ('a', 'b', 'c'), ('a', 'c'), ('ab',), ('a',), ()] + [
        tuple(f'j{i}_{k}' for i in range(3)) for k in range(RECENT_STRING_BLOCKS + 2)]
    blobs = [serialize_message(RobotState(
        joint_names=list(names), joint_positions=[float(len(names))] * len(names),
        joint_velocities=[0.0] * len(names), wrench_frames=list(names[:1])))
        for names in sets]
    for _ in range(3):
        for names, blob in zip(sets, blobs):
            view = read_robot_state(blob)
            assert view.joint_names == names and view.wrench_frames == names[:1]
            assert np.array_equal(view.joint_positions, [float(len(names))] * len(names))


def test_robot_state_reader_refuses_bad_bytes():
    from hrp2_description.wire import read_robot_state
    blob = serialize_message(RobotState(joint_names=['a', 'b'], joint_positions=[1.0, 2.0],
                                        joint_velocities=[0.0, 0.0]))
    for cut in (10, len(blob) // 2, len(blob) - 1):
        with pytest.raises(ValueError, match='truncated'):
            read_robot_state(blob[:cut])
    with pytest.raises(ValueError, match='little-endian'):
        read_robot_state(b'\x00\x00\x00\x00' + blob[4:])


@pytest.mark.parametrize('names, frame_id, rates', [
    (('a',), '', False), (('ab', 'abc', 'abcd', 'abcde'), 'odd', True),
    (tuple(f'joint_{i}' for i in range(30)), '', False), ((), 'w', True)])
def test_joint_command_reader_matches_rclpy(names, frame_id, rates):
    """Name lengths modulo 4, a frame id and velocities / efforts after the positions (not
    read) shift the alignment; positions of another length than the names come as sent."""
    from hrp2_description.wire import read_joint_command
    rng = np.random.default_rng(len(names))
    positions = rng.normal(size=len(names) + (1 if rates else 0)).tolist()
    msg = JointState(name=list(names), position=positions,
                     velocity=positions if rates else [], effort=positions[:1] if rates else [])
    msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 995_000_000
    msg.header.frame_id = frame_id
    sec, nanosec, got_names, got_positions = read_joint_command(serialize_message(msg))
    assert (sec, nanosec, got_names) == (7, 995_000_000, names)
    assert np.array_equal(got_positions, positions)


def test_joint_command_reader_refuses_bad_bytes():
    from hrp2_description.wire import read_joint_command
    blob = serialize_message(JointState(name=['a', 'b'], position=[1.25, -6.75]))
    last = blob.index(np.float64(-6.75).tobytes()) + 7    # into the last position's bytes
    for cut in (10, len(blob) // 2, last):
        with pytest.raises(ValueError, match='truncated'):
            read_joint_command(blob[:cut])
    with pytest.raises(ValueError, match='little-endian'):
        read_joint_command(b'\x00\x00\x00\x00' + blob[4:])


@pytest.mark.parametrize('n_polygon, tasks, hands, status', [
    (4, ('com', 'l_sole', 'r_sole', 'waist', 'posture'), 2, 'solved'),
    (8, ('com',), 0, 'solved inaccurate'),
    (0, (), 0, ''),
    (3, ('a', 'bb', 'ccc', 'dddd', 'eeeee'), 1, 'x')])
def test_wbc_state_writer_matches_rclpy(n_polygon, tasks, hands, status):
    """Empty and odd-length arrays and strings shift the alignment of what follows."""
    from geometry_msgs.msg import Point
    from hrp2_description.wire import wbc_state_bytes
    from hrp2_interfaces.msg import WbcState
    rng = np.random.default_rng(n_polygon)
    points = rng.normal(size=(5, 3))
    polygon = rng.normal(size=(n_polygon, 2))
    errors, forces = rng.normal(size=len(tasks)), rng.normal(size=hands)
    p = [Point(x=float(v[0]), y=float(v[1]), z=float(v[2])) for v in points]
    msg = WbcState(com=p[0], com_reference=p[1], static_balancing_point=p[2],
                   balancing_point_reference=p[3], balance_shift=p[4],
                   support_polygon=[Point(x=float(x), y=float(y)) for x, y in polygon],
                   com_margin=0.031, qp_solve_time=2.5e-4, qp_iterations=-7, qp_status=status,
                   task_names=list(tasks), task_errors=errors.tolist(),
                   hand_forces=forces.tolist(), phase='swing' * n_polygon, task_id='so-1',
                   plan_progress=0.25)
    msg.header.stamp.sec, msg.header.stamp.nanosec = 3, 5
    msg.header.frame_id = 'world'
    ours = wbc_state_bytes(3, 5, 'world', points, polygon, 0.031, 2.5e-4, -7, status, tasks,
                           errors, forces, 'swing' * n_polygon, 'so-1', 0.25)
    _assert_same_message(ours, msg)
