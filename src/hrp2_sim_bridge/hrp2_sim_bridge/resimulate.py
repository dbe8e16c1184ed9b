"""Re-simulation of a recorded run from its bag alone (ROS-free).

The bag holds the scene (``/sim/scene``, latched JSON), every command the controller sent
(``/joint_commands``, stamped with the state they answer) and every state the sim published.
A fresh :class:`~hrp2_sim_bridge.simulation.Simulation` (the class ``sim_bridge`` steps) is
built from the scene and driven the way the bridge drives it in lockstep: before the step
from t_k, the command stamped t_k is in force (the last one received for that stamp). The
states it produces are compared with the recorded ones at every tick.

With no lockstep miss in the recorded run, the same machine and the same MuJoCo build, the
states are bit-identical; otherwise the maximum deviation per quantity says how far apart.

The comparison ends at the state the last recorded command answers. A bag's tail holds
states whose commands it lacks: when the graph stops, the controller stops answering, or
exits before a command it sent (and the sim stepped on) reaches the recorder (seen in CI:
the last two commands of a run). Nor does the bag show whether that last recorded command
reached the sim: a controller that stops may get it to the recorder and not to the sim,
which then steps the last tick with the command before, after its lockstep timeout, and
counts a miss after its last recorded ``/sim/status`` (seen in CI: the state it produced
1.3e-7 rad off). The states after it are counted (``tail_states``), not compared; a tick
without a command before that is a gap (``missing_commands``).
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.mujoco_scene import ObjectSpec, ObstacleSpec, SceneSpec


class ResimError(RuntimeError):
    """The bag lacks what a re-simulation needs."""


def scene_from_json(text: str) -> SceneSpec:
    """The :class:`SceneSpec` ``sim_bridge`` published on ``/sim/scene``."""
    d = json.loads(text)
    return SceneSpec(d['scenario'],
                     obstacle=ObstacleSpec(**d['obstacle']) if d.get('obstacle') else None,
                     object=ObjectSpec(**d['object']) if d.get('object') else None)


@dataclasses.dataclass
class ResimResult:
    """Deviation of the re-simulated states from the recorded ones."""

    ticks: int                       # states compared
    commands: int                    # distinct command stamps applied
    max_deviation: dict              # quantity -> max |recorded - re-simulated| [rad, m]
    first_difference_s: float | None  # earliest stamp where anything differs
    lockstep_misses: int | None      # as the recorded /sim/status said (a miss breaks it)
    missing_commands: list[float]    # stamps stepped with no recorded command [s]
    tail_states: int = 0             # states after the one the last recorded command answers

    @property
    def identical(self) -> bool:
        return all(v == 0.0 for v in self.max_deviation.values())


def _stamp(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def resimulate(bag: dict, progress=None) -> ResimResult:
    """Re-simulate ``bag`` (topic -> messages: ``/sim/scene``, ``/joint_commands``,
    ``/joint_states``, ``/odom``, optional ``/scene/object`` and ``/sim/status``).

    Args:
        progress: called with the fraction done now and then (or None).

    Raises:
        ResimError: no scene or no commands in the bag.
    """
    from hrp2_sim_bridge.simulation import Simulation
    if not bag.get('/sim/scene'):
        raise ResimError('the bag has no /sim/scene (recorded before the sim published its '
                         'scene); it cannot be re-simulated')
    if not bag.get('/joint_commands'):
        raise ResimError('the bag has no /joint_commands')
    scene = scene_from_json(bag['/sim/scene'][-1].data)
    commands: dict[int, tuple[list[str], np.ndarray]] = {}
    for msg in bag['/joint_commands']:              # log order: the last one per stamp wins
        commands[_stamp(msg)] = (list(msg.name), np.array(msg.position, float))
    odom = {_stamp(m): m for m in bag['/odom']}
    objects = {_stamp(m): m for m in bag.get('/scene/object', [])}
    states = sorted({_stamp(m): m for m in bag['/joint_states']}.items())
    status = bag.get('/sim/status') or []
    misses = int(status[-1].lockstep_misses) if status else None
    sim = Simulation(scene)
    index = [JOINT_NAMES.index(n) for n in states[0][1].name] if states else []
    deviation = {'joint_positions_rad': 0.0, 'joint_velocities_rad_s': 0.0,
                 'base_position_m': 0.0, 'base_orientation': 0.0}
    if scene.object is not None:
        deviation['object_position_m'] = 0.0
    first_difference, compared, missing = None, 0, []
    last_command = max(commands)
    for k, (stamp, js) in enumerate(states):
        sim_ns = int(round(sim.time * 1e9))
        if sim_ns != stamp:
            continue            # the sim re-published t = 0 while it waited: same state
        s = sim.state()
        diffs = {'joint_positions_rad': np.abs(np.asarray(js.position) - s.joint_positions[index]),
                 'joint_velocities_rad_s': np.abs(np.asarray(js.velocity)
                                                  - s.joint_velocities[index])}
        od = odom.get(stamp)
        if od is not None:
            p, q = od.pose.pose.position, od.pose.pose.orientation
            diffs['base_position_m'] = np.abs(np.array([p.x, p.y, p.z]) - s.base_position)
            diffs['base_orientation'] = np.abs(np.array([q.x, q.y, q.z, q.w])
                                               - s.base_quat_xyzw)
        obj = objects.get(stamp)
        if obj is not None and s.object_pose is not None:
            p = obj.pose.position
            diffs['object_position_m'] = np.abs(np.array([p.x, p.y, p.z]) - s.object_pose[0])
        for key, d in diffs.items():
            worst = float(np.max(d)) if d.size else 0.0
            deviation[key] = max(deviation[key], worst)
            if worst > 0.0 and first_difference is None:
                first_difference = stamp * 1e-9
        compared += 1
        if stamp >= last_command:           # the state the last recorded command answers
            return ResimResult(compared, len(commands), deviation, first_difference, misses,
                               missing, tail_states=len(states) - k - 1)
        if stamp in commands:
            sim.set_command(*commands[stamp])
        else:   # a lockstep miss, or a command the bag lacks: the bridge kept the last one
            missing.append(stamp * 1e-9)
        sim.step()
        if progress is not None and k % 2000 == 0:
            progress(k / max(1, len(states)))
    return ResimResult(compared, len(commands), deviation, first_difference, misses, missing)
