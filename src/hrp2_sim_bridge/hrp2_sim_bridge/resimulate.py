"""Re-simulation of a recorded run from its bag alone (ROS-free).

The bag holds the scene (``/sim/scene``, latched JSON), every command the controller sent
(``/joint_commands``, stamped with the state they answer) and every state the sim published.
A fresh :class:`~hrp2_sim_bridge.simulation.Simulation` (the class ``sim_bridge`` steps) is
built from the scene and driven the way the bridge drives it in lockstep: before the step
from t_k, the command stamped t_k is in force (the last one received for that stamp). The
states it produces are compared with the recorded ones at every tick the bag holds a state
for: a recorder that subscribed late lost the first states, not the commands, so the
re-simulation still starts at t = 0 and compares from the first recorded state on
(``first_state_s``).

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
    first_state_s: float | None = None  # stamp of the first recorded state compared [s]

    @property
    def identical(self) -> bool:
        """Every compared state equal, and at least one compared."""
        return self.ticks > 0 and all(v == 0.0 for v in self.max_deviation.values())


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
    # one per stamp: the sim re-publishes t = 0 while it waits, the same state
    states = {_stamp(m): m for m in bag['/joint_states']}
    status = bag.get('/sim/status') or []
    misses = int(status[-1].lockstep_misses) if status else None
    sim = Simulation(scene)
    names = next(iter(states.values())).name if states else []
    index = [JOINT_NAMES.index(n) for n in names]
    deviation = {'joint_positions_rad': 0.0, 'joint_velocities_rad_s': 0.0,
                 'base_position_m': 0.0, 'base_orientation': 0.0}
    if scene.object is not None:
        deviation['object_position_m'] = 0.0
    first_difference, first_state, compared, missing = None, None, 0, []
    last_command = max(commands)
    ticks = 0
    while True:
        stamp = int(round(sim.time * 1e9))
        js = states.get(stamp)
        if js is not None:
            s = sim.state()
            diffs = {'joint_positions_rad': np.abs(np.asarray(js.position)
                                                   - s.joint_positions[index]),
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
                diffs['object_position_m'] = np.abs(np.array([p.x, p.y, p.z])
                                                    - s.object_pose[0])
            for key, d in diffs.items():
                worst = float(np.max(d)) if d.size else 0.0
                deviation[key] = max(deviation[key], worst)
                if worst > 0.0 and first_difference is None:
                    first_difference = stamp * 1e-9
            compared += 1
            if first_state is None:
                first_state = stamp * 1e-9
        if stamp >= last_command:           # the state the last recorded command answers
            break
        if stamp in commands:
            sim.set_command(*commands[stamp])
        else:   # a lockstep miss, or a command the bag lacks: the bridge kept the last one
            missing.append(stamp * 1e-9)
        sim.step()
        ticks += 1
        if progress is not None and ticks % 2000 == 0:
            progress(stamp / max(1, last_command))
    return ResimResult(compared, len(commands), deviation, first_difference, misses, missing,
                       tail_states=sum(1 for t in states if t > stamp),
                       first_state_s=first_state)
