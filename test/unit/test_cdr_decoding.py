"""read_topics' compiled CDR decoders (hrp2_tasks.cdr_decoding) against mcap_ros2's decoding:
messages serialized by rclpy (Fast DDS's CDR) into a bag by the project's own writer, with
the cases that shift offsets (empty and one-element sequences of every width, strings of
length 0, 1 and multi-byte UTF-8, bools, signed and unsigned integers of each width, fixed
arrays, nested arrays, an empty message)."""

import math
import struct

import pytest
from geometry_msgs.msg import Point, Wrench
from hrp2_interfaces.msg import Contact, ContactArray, RobotState, TaskStatus, WbcState
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter, ParameterEvent, ParameterValue
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState, NavSatFix, NavSatStatus
from std_msgs.msg import Empty

from hrp2_bringup.message_definition import full_definition
from hrp2_bringup.ros2_bag_writer import QosProfile, Ros2BagWriter
from hrp2_tasks.cdr_decoding import Unsupported, bag_decoder, compiled_decoder
from hrp2_tasks.run_statistics import read_topics


def _values(n: int) -> ParameterValue:
    """A parameter value whose every array has ``n`` elements (0 and 1 misalign the rest)."""
    return ParameterValue(
        type=n, bool_value=bool(n % 2), integer_value=-2 ** 62 + n, double_value=-1.5 * n,
        string_value='é' * n, byte_array_value=[bytes([i]) for i in range(n)],
        bool_array_value=[i % 2 == 0 for i in range(n)],
        integer_array_value=[-i for i in range(n)],
        double_array_value=[0.25 * i for i in range(n)],
        string_array_value=['', 'xx', 'ü'][:n])


def _messages() -> dict:
    """topic -> (type name, messages)."""
    events = [ParameterEvent(node='/n' * n, new_parameters=[
        Parameter(name='p' * k, value=_values(k)) for k in range(n)]) for n in range(4)]
    events[2].stamp.sec, events[2].stamp.nanosec = -3, 999_999_999
    states = [WbcState(phase='', task_id='t' * n, hand_forces=[1.0] * n,
                       support_polygon=[Point(x=float(i), y=-1.0, z=0.5) for i in range(n)],
                       task_errors=[math.pi] * n) for n in range(3)]
    contacts = [ContactArray(contacts=[Contact(geom1='floor', geom2='l' * (k + 1),
                                               kind='sole_floor', distance=-1e-4 * k,
                                               normal_force=12.5)
                                       for k in range(n)]) for n in (0, 1, 3)]
    joints = [JointState(name=['a', 'bé', ''][:n], position=[0.1] * n, velocity=[], effort=[2.0])
              for n in range(4)]
    odom = Odometry(child_frame_id='base_link')
    odom.pose.covariance[5] = 7.0
    odom.twist.twist.angular.z = -0.5
    wrench = Wrench()
    wrench.torque.y = -4.0
    robot = RobotState(joint_names=['j1', 'j2'], joint_positions=[0.5, -0.5],
                       wrench_frames=['l_wrist'], wrenches=[wrench])
    fixes = [NavSatFix(status=NavSatStatus(status=s, service=65535), latitude=-33.9,
                       position_covariance=[float(i) for i in range(9)],
                       position_covariance_type=3) for s in (-1, 2)]
    status = TaskStatus(task_id='pivot-1', phase='incline', progress=0.5)
    return {'/parameter_events': ('rcl_interfaces/msg/ParameterEvent', events),
            '/wbc/state': ('hrp2_interfaces/msg/WbcState', states),
            '/sim/contacts': ('hrp2_interfaces/msg/ContactArray', contacts),
            '/joint_states': ('sensor_msgs/msg/JointState', joints),
            '/odom': ('nav_msgs/msg/Odometry', [odom]),
            '/sim/robot_state': ('hrp2_interfaces/msg/RobotState', [robot]),
            '/task/status': ('hrp2_interfaces/msg/TaskStatus', [status]),
            '/fix': ('sensor_msgs/msg/NavSatFix', fixes),
            '/empty': ('std_msgs/msg/Empty', [Empty(), Empty()])}


def _same(a, b, path: str) -> None:
    """Field by field: the same names, types and values."""
    if isinstance(b, list):
        assert isinstance(a, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f'{path}[{i}]')
    elif hasattr(b, '__slots__'):
        assert list(a.__slots__) == list(b.__slots__), path
        for name in b.__slots__:
            _same(getattr(a, name), getattr(b, name), f'{path}.{name}')
    else:
        assert type(a) is type(b) and a == b, (path, a, b)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    writer = Ros2BagWriter(tmp_path_factory.mktemp('cdr') / 'bag')
    t = 1_000
    for topic, (type_name, messages) in _messages().items():
        writer.add_topic(topic, type_name, full_definition(type_name), [QosProfile()])
        for msg in messages:
            writer.write(topic, serialize_message(msg), t)
            t += 1_000
    return writer.close()


def test_compiled_decoders_give_what_mcap_ros2_gives(bag):
    from mcap_ros2.reader import read_ros2_messages
    topics = list(_messages())
    fast = read_topics(bag, topics)
    slow = {t: [] for t in topics}
    for m in read_ros2_messages(str(bag), topics=topics):
        slow[m.channel.topic].append(m.ros_msg)
    for topic, (_, messages) in _messages().items():
        assert len(fast[topic]) == len(slow[topic]) == len(messages), topic
        _same(fast[topic], slow[topic], topic)
    # and they hold what was sent (not only what mcap_ros2 makes of it)
    assert fast['/parameter_events'][3].new_parameters[2].value.string_array_value == ['', 'xx']
    assert fast['/parameter_events'][2].stamp.sec == -3
    assert fast['/joint_states'][2].name == ['a', 'bé']
    assert fast['/wbc/state'][2].support_polygon[1].x == 1.0
    assert fast['/odom'][0].pose.covariance[5] == 7.0
    assert fast['/sim/contacts'][2].contacts[2].geom2 == 'lll'
    assert [f.status.status for f in fast['/fix']] == [-1, 2]         # int8
    assert fast['/fix'][0].status.service == 65535                     # uint16
    assert fast['/fix'][1].position_covariance[8] == 8.0


def test_what_it_does_not_decode_is_left_to_mcap_ros2():
    assert compiled_decoder('pkg/msg/W', 'wstring text\n') is None
    assert compiled_decoder('pkg/msg/K', 'float64 lambda\n') is None
    decode = compiled_decoder('pkg/msg/D', 'float64 x\n')
    assert decode(b'\x00\x01\x00\x00' + struct.pack('<d', 2.5)).x == 2.5
    big_endian = b'\x00\x00\x00\x00' + struct.pack('>d', 2.5)
    with pytest.raises(Unsupported):
        decode(big_endian)
    from mcap.records import Schema                 # read_topics' decoder: mcap_ros2 then
    for field in ('x', 'lambda'):                   # big-endian; a schema not compiled
        schema = Schema(id=1, name='pkg/msg/D', encoding='ros2msg',
                        data=f'float64 {field}\n'.encode())
        assert getattr(bag_decoder(schema, 'cdr')(big_endian), field) == 2.5
