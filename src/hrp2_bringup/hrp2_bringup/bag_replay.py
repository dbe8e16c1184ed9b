"""Reading a recorded run back (ROS-free): where its files are, what the bag holds, the raw
messages in time order, and the comparison of a report with numbers re-derived from the bag.

A *run* is what a task script writes into its ``--out`` directory: ``bag/bag_0.mcap`` (with
``bag/metadata.yaml``), ``report.json`` and figures. Every function here takes the run
directory, the bag directory or the ``.mcap`` file itself.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Iterator

import yaml


class ReplayError(RuntimeError):
    """A run or bag that cannot be used, with what is wrong in plain words."""


@dataclasses.dataclass(frozen=True)
class RunFiles:
    """The files of one recorded run."""

    mcap: Path
    report: Path | None    # report.json beside the bag, if there is one
    run_dir: Path


def locate(run: str | Path) -> RunFiles:
    """The bag and report of ``run`` (a run directory, a bag directory or an ``.mcap`` file).

    Raises:
        ReplayError: nothing usable there.
    """
    path = Path(run)
    if not path.exists():
        raise ReplayError(f'{path} does not exist')
    if path.is_file():
        if path.suffix != '.mcap':
            raise ReplayError(f'{path} is not an .mcap file')
        mcap = path
    else:
        found = sorted(path.glob('*.mcap')) or sorted(path.glob('bag/*.mcap'))
        if not found:
            raise ReplayError(f'no .mcap file in {path} or {path / "bag"}')
        mcap = found[0]
    run_dir = mcap.parent.parent if mcap.parent.name == 'bag' else mcap.parent
    report = run_dir / 'report.json'
    return RunFiles(mcap, report if report.is_file() else None, run_dir)


@dataclasses.dataclass(frozen=True)
class TopicInfo:
    """One recorded topic."""

    name: str
    type_name: str
    count: int
    qos: list[dict]          # offered QoS profiles of its publishers (rosbag2 dictionaries)

    @property
    def latched(self) -> bool:
        """All publishers transient local (``/robot_description``, ``/scene/obstacle``...)."""
        return bool(self.qos) and all(q.get('durability') == 'transient_local'
                                      for q in self.qos)

    @property
    def best_effort(self) -> bool:
        """Any publisher best effort."""
        return any(q.get('reliability') == 'best_effort' for q in self.qos)

    @property
    def depth(self) -> int:
        """History depth to publish it again with."""
        return max([int(q.get("depth", 0)) for q in self.qos] + [1 if self.latched else 10])


@dataclasses.dataclass(frozen=True)
class BagInfo:
    """What ``ros2 bag info`` prints, plus whether the file was cut short."""

    path: Path
    size_bytes: int
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicInfo]
    complete: bool           # the summary section is there (the recorder closed the file)
    problem: str             # why it is not complete, '' when it is

    @property
    def duration_s(self) -> float:
        return max(0, self.end_ns - self.start_ns) * 1e-9

    def topic(self, name: str) -> TopicInfo | None:
        return next((t for t in self.topics if t.name == name), None)

    def format(self) -> str:
        """A ``ros2 bag info``-like text."""
        def stamp(ns: int) -> str:
            import datetime
            when = datetime.datetime.fromtimestamp(ns * 1e-9, datetime.timezone.utc)
            return f'{when:%b %d %Y %H:%M:%S.%f} UTC ({ns * 1e-9:.9f})'
        lines = [f'Files:             {self.path.name}',
                 f'Bag size:          {self.size_bytes / 2**20:.1f} MiB',
                 'Storage id:        mcap',
                 f'Duration:          {self.duration_s:.3f} s',
                 f'Start:             {stamp(self.start_ns)}',
                 f'End:               {stamp(self.end_ns)}',
                 f'Messages:          {self.message_count}']
        if not self.complete:
            lines.append(f'Incomplete:        {self.problem}')
        lines.append('Topic information:')
        width = max([len(t.name) for t in self.topics] or [0])
        for t in self.topics:
            qos = ', '.join(sorted({f'{q.get("reliability")}/{q.get("durability")}/'
                                    f'depth {q.get("depth")}' for q in t.qos})) or 'unknown'
            lines.append(f'  {t.name:{width}s}  {t.type_name:36s} {t.count:8d} msgs  '
                         f'QoS {qos}')
        return '\n'.join(lines)


def _broken_bag_errors() -> tuple[type[Exception], ...]:
    """What the ``mcap`` readers raise where a file that was cut short breaks off: which one
    depends on the record the cut falls in (a chunk, a message index, the summary)."""
    import struct

    from mcap.exceptions import McapError
    return (McapError, ValueError, EOFError, OSError, KeyError, struct.error)


def _qos_list(channel) -> list[dict]:
    text = channel.metadata.get('offered_qos_profiles', '')
    try:
        loaded = yaml.safe_load(text) if text else []
    except yaml.YAMLError:
        return []
    return loaded if isinstance(loaded, list) else []


def bag_info(mcap: str | Path) -> BagInfo:
    """Duration, message counts, types and QoS of a bag; a bag cut short (no summary: the
    recorder was killed) is read linearly up to where it breaks.

    Raises:
        ReplayError: not an MCAP file at all.
    """
    from mcap.reader import NonSeekingReader, make_reader
    broken = _broken_bag_errors()
    path = Path(mcap)
    size = path.stat().st_size
    with path.open('rb') as stream:
        try:
            summary = make_reader(stream).get_summary()
        except broken as exc:
            summary, problem = None, f'no readable summary at the end of the file ({exc})'
        else:
            problem = '' if summary is not None else 'no summary at the end of the file'
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            topics = [TopicInfo(ch.topic, summary.schemas[ch.schema_id].name
                                if ch.schema_id in summary.schemas else '?',
                                int(stats.channel_message_counts.get(cid, 0)), _qos_list(ch))
                      for cid, ch in sorted(summary.channels.items())]
            return BagInfo(path, size, int(stats.message_start_time),
                           int(stats.message_end_time), int(stats.message_count),
                           sorted(topics, key=lambda t: t.name), True, '')
        stream.seek(0)
        counts: dict[int, int] = {}
        channels, schemas = {}, {}
        first, last, total = None, 0, 0
        try:
            for schema, channel, message in NonSeekingReader(stream).iter_messages(
                    log_time_order=False):    # stream: a sorted read would buffer it all
                channels[channel.id] = channel
                if schema is not None:
                    schemas[channel.id] = schema.name
                counts[channel.id] = counts.get(channel.id, 0) + 1
                first = message.log_time if first is None else min(first, message.log_time)
                last = max(last, message.log_time)
                total += 1
        except broken as exc:
            problem += f'; the data breaks off after {total} messages ({type(exc).__name__})'
        if total == 0 and not channels:
            raise ReplayError(f'{path} holds no readable MCAP messages ({problem})')
        topics = [TopicInfo(ch.topic, schemas.get(cid, '?'), counts.get(cid, 0), _qos_list(ch))
                  for cid, ch in channels.items()]
        return BagInfo(path, size, first or 0, last, total, sorted(topics, key=lambda t: t.name),
                       False, problem + ' (file cut short: the recorder did not close it)')


def raw_messages(mcap: str | Path, topics: list[str] | None = None,
                 start_ns: int | None = None, end_ns: int | None = None
                 ) -> Iterator[tuple[str, int, bytes]]:
    """(topic, log time [ns], CDR bytes) in log-time order; a bag cut short (no summary: the
    recorder was killed) in file order, which is the order the recorder received them, up
    to where it breaks (a log-time-ordered read of such a file yields nothing)."""
    from mcap.reader import NonSeekingReader, make_reader
    broken = _broken_bag_errors()
    with Path(mcap).open('rb') as stream:
        try:
            complete = make_reader(stream).get_summary() is not None
        except broken:
            complete = False
        stream.seek(0)
        reader = make_reader(stream) if complete else NonSeekingReader(stream)
        try:
            for _, channel, message in reader.iter_messages(
                    topics=topics, start_time=start_ns, end_time=end_ns,
                    log_time_order=complete):
                yield channel.topic, message.log_time, message.data
        except broken:
            return


# -- report vs bag -------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Comparison:
    """One metric of report.json against the same metric re-derived from the bag."""

    name: str
    recorded: object
    recomputed: object
    tolerance: float
    ok: bool


def _flatten(prefix: str, value) -> dict:
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            out.update(_flatten(f'{prefix}.{k}' if prefix else str(k), v))
        return out
    return {prefix: value}


def compare(report: dict, recomputed: dict, names: list[str], tolerance: float) -> list[Comparison]:
    """Compare ``names`` (dotted paths into nested dictionaries, e.g. ``grasp_force.l.mean_n``)
    of the report with the recomputed numbers: numbers within ``tolerance`` (absolute, SI
    units), everything else equal. A metric missing on one side fails."""
    flat_r, flat_c = _flatten('', report), _flatten('', recomputed)
    rows = []
    for name in names:
        a, b = flat_r.get(name, '<missing>'), flat_c.get(name, '<missing>')
        numbers = (isinstance(a, (int, float)) and isinstance(b, (int, float))
                   and not isinstance(a, bool) and not isinstance(b, bool))
        if numbers:
            ok = (math.isfinite(a) and math.isfinite(b) and abs(a - b) <= tolerance) or a == b
        else:
            ok = a == b and a != '<missing>'
        rows.append(Comparison(name, a, b, tolerance, bool(ok)))
    return rows


def format_comparison(rows: list[Comparison]) -> str:
    """A table: metric, report.json, recomputed from the bag, verdict."""
    def show(v) -> str:
        if isinstance(v, float):
            return f'{v:.6g}'
        return str(v)
    width = max([len(r.name) for r in rows] or [6])
    lines = [f'{"metric":{width}s}  {"report.json":>14s}  {"from the bag":>14s}  ',
             '-' * (width + 40)]
    for r in rows:
        lines.append(f'{r.name:{width}s}  {show(r.recorded):>14s}  {show(r.recomputed):>14s}  '
                     f'{"ok" if r.ok else "DIFFERS"}')
    return '\n'.join(lines)
