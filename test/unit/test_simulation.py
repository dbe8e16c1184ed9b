"""The simulation core: warnings-free scenarios, determinism, commands, divergence."""

import numpy as np
import pytest

from hrp2_description.joint_names import JOINT_NAMES
from hrp2_description.mujoco_scene import SCENARIOS, SceneError, SceneSpec, default_scene
from hrp2_sim_bridge.simulation import CommandError, Simulation, SimulationDiverged


def _run(sim, commands):
    states = []
    for command in commands:
        sim.set_command(JOINT_NAMES, command)
        sim.step()
        states.append(np.concatenate([sim.data.qpos, sim.data.qvel]))
    return np.array(states)


def _noisy_commands(sim, seconds, seed, amplitude=0.02):
    rng = np.random.default_rng(seed)
    n = int(round(seconds / 0.005))
    return sim.home_joint_positions + amplitude * rng.standard_normal((n, 30))


@pytest.mark.parametrize('scenario', SCENARIOS)
def test_each_scenario_steps_two_seconds_without_warnings(scenario):
    sim = Simulation(default_scene(scenario))
    _run(sim, _noisy_commands(sim, 2.0, seed=1))
    assert not sim.diverged
    assert all(w.number == 0 for w in sim.data.warning)
    state = sim.state()
    assert state.base_position[2] > 0.6  # still standing
    assert not [c for c in state.contacts if c.kind == 'robot_floor']


def test_determinism_bit_identical():
    sims = [Simulation(default_scene('pivot')) for _ in range(2)]
    commands = _noisy_commands(sims[0], 1.0, seed=5)
    a, b = (_run(s, commands) for s in sims)
    assert np.array_equal(a, b)


def test_standing_weight_on_the_ankles():
    sim = Simulation(default_scene('stand'))
    _run(sim, [sim.home_joint_positions] * 400)
    s = sim.state()
    fz = s.wrenches['l_ankle'].force[2] + s.wrenches['r_ankle'].force[2]
    weight = sim.robot_mass() * 9.81
    assert fz == pytest.approx(weight, rel=0.02)
    assert s.wrenches['l_ankle'].force[2] == pytest.approx(s.wrenches['r_ankle'].force[2],
                                                           rel=0.01)


def test_bad_commands_are_rejected_and_limits_clamped():
    sim = Simulation(default_scene('stand'))
    before = sim.command
    with pytest.raises(CommandError, match='non-finite'):
        sim.set_command(['l_knee'], [float('nan')])
    with pytest.raises(CommandError, match='2 names but 1 positions'):
        sim.set_command(['l_knee', 'r_knee'], [0.1])
    with pytest.raises(CommandError, match="unknown joint names \\['left_knee'\\]"):
        sim.set_command(['left_knee'], [0.1])
    assert np.array_equal(sim.command, before)
    result = sim.set_command(['l_knee', 'r_knee'], [10.0, 0.5])
    assert result.clamped == 1
    assert sim.command[JOINT_NAMES.index('l_knee')] == pytest.approx(np.radians(150), abs=1e-5)


def test_divergence_stops_stepping_until_reset():
    sim = Simulation(default_scene('stand'))
    sim.data.qvel[:] = np.nan
    with pytest.raises(SimulationDiverged, match='/sim/reset'):
        sim.step()
    with pytest.raises(SimulationDiverged):
        sim.step()
    sim.reset(default_scene('stand'))
    sim.step()
    assert not sim.diverged


def test_reset_to_an_unknown_scenario_changes_nothing():
    sim = Simulation(default_scene('stepover'))
    with pytest.raises(SceneError, match='valid: stand, stepover, pivot'):
        sim.reset(SceneSpec('swim'))
    assert sim.scene.scenario == 'stepover'


def test_the_legs_collide_with_each_other():
    """The left leg against the right one is a contact (kind robot_self), measured by MuJoCo:
    both hips rolled inwards by 15 deg cross the feet; at half-sitting there is none."""
    import mujoco
    sim = Simulation(default_scene('stand'))
    assert not [c for c in sim.state().contacts if c.kind == 'robot_self']
    for side, sign in (('l', -1.0), ('r', 1.0)):      # roll each leg towards the other one
        j = sim.model.joint(f'{side}_hip_roll')
        sim.data.qpos[j.qposadr[0]] = sign * np.radians(15.0)
    sim.data.qpos[2] += 0.2                            # in the air, off the floor
    mujoco.mj_forward(sim.model, sim.data)
    crossing = [c for c in sim.state().contacts if c.kind == 'robot_self']
    assert crossing, 'crossed legs must touch'
    assert all({c.body1[:2], c.body2[:2]} == {'l_', 'r_'} for c in crossing)
