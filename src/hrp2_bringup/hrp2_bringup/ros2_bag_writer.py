"""A rosbag2-compatible MCAP writer (ROS-free).

Writes what ``ros2 bag record -s mcap`` on Jazzy writes: profile ``ros2``, one schema of
encoding ``ros2msg`` per type (full text with dependencies), channels of message encoding
``cdr`` carrying ``offered_qos_profiles`` (and ``topic_type_hash`` when known), chunked with
zstd, with statistics and summary, plus the ``rosbag2`` metadata record. A ``metadata.yaml``
is written beside the file on close, so the bag directory opens with ``ros2 bag info DIR``,
rosbags' ``Reader(DIR)`` and the file alone with any MCAP reader.
"""

from __future__ import annotations

import dataclasses
import threading
from pathlib import Path

import yaml
from mcap.writer import CompressionType, Writer

ROSBAG2_VERSION = 9  # metadata version written by Jazzy's rosbag2
ROS_DISTRO = 'jazzy'
INFINITE_DURATION = {'sec': 2147483647, 'nsec': 4294967295}  # rmw "infinite" as rosbag2 dumps it


@dataclasses.dataclass(frozen=True)
class QosProfile:
    """The QoS fields rosbag2 stores for each offered publisher profile."""

    reliability: str = 'reliable'   # 'reliable' | 'best_effort'
    durability: str = 'volatile'    # 'volatile' | 'transient_local'
    history: str = 'keep_last'
    depth: int = 10

    def as_rosbag2(self) -> dict:
        """The profile as a rosbag2 v9 metadata dictionary."""
        return {
            'history': self.history, 'depth': self.depth, 'reliability': self.reliability,
            'durability': self.durability, 'deadline': dict(INFINITE_DURATION),
            'lifespan': dict(INFINITE_DURATION), 'liveliness': 'automatic',
            'liveliness_lease_duration': dict(INFINITE_DURATION),
            'avoid_ros_namespace_conventions': False,
        }


@dataclasses.dataclass
class _Topic:
    name: str
    type_name: str
    channel_id: int
    qos: list[QosProfile]
    type_hash: str
    count: int = 0


class Ros2BagWriter:
    """Write one rosbag2 bag directory holding a single MCAP file.

    Thread-safe: :meth:`write` may be called from several executor threads.

    Args:
        bag_dir: directory to create (must not exist, or be empty).
        chunk_size: bytes per MCAP chunk before it is compressed and written [B].
    """

    def __init__(self, bag_dir: str | Path, chunk_size: int = 1 << 20) -> None:
        self.bag_dir = Path(bag_dir)
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        if any(self.bag_dir.iterdir()):
            raise FileExistsError(f'bag directory {self.bag_dir} is not empty')
        self.mcap_path = self.bag_dir / f'{self.bag_dir.name}_0.mcap'
        self._stream = self.mcap_path.open('wb')
        self._writer = Writer(self._stream, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library='hrp2_bringup recorder')
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._lock = threading.Lock()
        self._first_ns: int | None = None
        self._last_ns = 0
        self._closed = False

    @property
    def topics(self) -> dict[str, int]:
        """Messages written per topic."""
        with self._lock:
            return {name: t.count for name, t in self._topics.items()}

    def add_topic(self, name: str, type_name: str, definition: str,
                  qos: list[QosProfile], type_hash: str = '') -> None:
        """Register a topic before writing to it.

        Args:
            name: topic name, e.g. ``/joint_states``.
            type_name: ``pkg/msg/Name``.
            definition: full ``ros2msg`` text (see :mod:`message_definition`).
            qos: offered QoS profiles of the publishers.
            type_hash: ``RIHS01_...`` type hash, if known.
        """
        with self._lock:
            if name in self._topics:
                return
            if type_name not in self._schemas:
                self._schemas[type_name] = self._writer.register_schema(
                    name=type_name, encoding='ros2msg', data=definition.encode())
            metadata = {'offered_qos_profiles': yaml.safe_dump(
                [q.as_rosbag2() for q in qos], sort_keys=False)}
            if type_hash:
                metadata['topic_type_hash'] = type_hash
            channel_id = self._writer.register_channel(
                topic=name, message_encoding='cdr', schema_id=self._schemas[type_name],
                metadata=metadata)
            self._topics[name] = _Topic(name, type_name, channel_id, list(qos), type_hash)

    def flush(self) -> None:
        """Write the chunk in progress (if any) and flush the file: what was written so far
        survives the process being killed."""
        with self._lock:
            if not self._closed:
                self._writer.flush()

    def write(self, topic: str, data: bytes, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized (CDR) message.

        Args:
            topic: a topic registered with :meth:`add_topic`.
            data: CDR bytes as received.
            log_time_ns: receive time [ns since epoch].
            publish_time_ns: publish time [ns]; defaults to ``log_time_ns``.
        """
        with self._lock:
            if self._closed:
                raise RuntimeError('bag already closed')
            entry = self._topics[topic]
            self._writer.add_message(
                channel_id=entry.channel_id, log_time=log_time_ns, data=data,
                publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
                sequence=entry.count)
            entry.count += 1
            if self._first_ns is None:
                self._first_ns = log_time_ns
            self._first_ns = min(self._first_ns, log_time_ns)
            self._last_ns = max(self._last_ns, log_time_ns)

    def _bag_metadata(self) -> dict:
        start = self._first_ns or 0
        duration = max(0, self._last_ns - start)
        count = sum(t.count for t in self._topics.values())
        return {'rosbag2_bagfile_information': {
            'version': ROSBAG2_VERSION,
            'storage_identifier': 'mcap',
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [{
                'topic_metadata': {
                    'name': t.name, 'type': t.type_name, 'serialization_format': 'cdr',
                    'offered_qos_profiles': [q.as_rosbag2() for q in t.qos],
                    'type_description_hash': t.type_hash,
                },
                'message_count': t.count,
            } for t in self._topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'relative_file_paths': [self.mcap_path.name],
            'files': [{
                'path': self.mcap_path.name,
                'starting_time': {'nanoseconds_since_epoch': start},
                'duration': {'nanoseconds': duration},
                'message_count': count,
            }],
            'custom_data': {},
            'ros_distro': ROS_DISTRO,
        }}

    def close(self) -> Path:
        """Write the metadata record, summary and ``metadata.yaml``. Idempotent.

        Returns:
            Path of the MCAP file.
        """
        with self._lock:
            if self._closed:
                return self.mcap_path
            self._closed = True
            metadata = self._bag_metadata()
            self._writer.add_metadata('rosbag2', {
                'serialized_metadata': yaml.safe_dump(metadata, sort_keys=False),
                'ros_distro': ROS_DISTRO})
            self._writer.finish()
            self._stream.close()
            (self.bag_dir / 'metadata.yaml').write_text(yaml.safe_dump(metadata, sort_keys=False))
        return self.mcap_path
