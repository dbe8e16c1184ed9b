"""Pivot results from a recorded run, measured in the simulation's own data (ROS-free).

From the run's MCAP bag (``mcap_ros2``): the box pose (``/scene/object``, ground truth of the
sim), the wrist forces (``/ft/{l,r}_wrist``, the sim's sensors), the robot state
(``/joint_states`` + ``/odom``: CoM recomputed with Pinocchio, the support polygon from the
measured soles that touch the floor), the controller's view (``/wbc/state``: phases, static
balancing point) and the plan summary (``/pivot/plan_summary``: the rigid prediction).
Figures: the box footprint from above at the start and after each sequence (cf. the paper's
Fig. 5), both grasp forces against time with the set point, CoM and static balancing point
against the support polygon.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hrp2_description.world_constants import CONTROL_PERIOD_S
from hrp2_description.quaternion import quat_xyzw_yaw
from hrp2_tasks.stamps import header_seconds

TOPICS = ('/scene/object', '/ft/l_wrist', '/ft/r_wrist', '/wbc/state', '/joint_states', '/odom',
          '/pivot/plan_summary', '/sim/contacts', '/task/status')
PALM_GEOMS = ('l_hand_link_collision', 'r_hand_link_collision')  # the intended contacts
PAPER_GRASP_FORCE = 25.0     # [N] when a bag has no plan summary
HELD_PHASES = ('hold', 'recentre', 'incline', 'rotate', 'lower', 'settle', 'step')


def read_bag(path: str | Path) -> dict:
    """The topics a pivot report needs, as lists of messages (time-ordered)."""
    from hrp2_tasks.run_statistics import read_topics
    return read_topics(path, TOPICS)


def _yaw(q) -> float:
    return quat_xyzw_yaw((q.x, q.y, q.z, q.w))


def _tilt_deg(q) -> float:
    from hrp2_description.quaternion import quat_xyzw_to_matrix
    r = quat_xyzw_to_matrix([q.x, q.y, q.z, q.w])
    return math.degrees(math.acos(float(np.clip(r[2, 2], -1.0, 1.0))))


def phase_at(bag: dict) -> tuple[np.ndarray, list[str]]:
    """Times [s] and controller phases of the recorded /wbc/state."""
    states = bag['/wbc/state']
    return np.array([header_seconds(s) for s in states]), [s.phase for s in states]


def _held_mask(times: np.ndarray, state_t: np.ndarray, phases: list[str],
               which: tuple[str, ...] = HELD_PHASES) -> np.ndarray:
    """For each time: whether the controller was in one of ``which`` (default: a phase where
    the box is held)."""
    if not len(state_t):
        return np.zeros(len(times), bool)
    idx = np.clip(np.searchsorted(state_t, times, side='right') - 1, 0, len(phases) - 1)
    held = np.array([p in which for p in phases])
    return held[idx]


def _bottom_centre(pose, half_height: float) -> np.ndarray:
    """Centre of the box's bottom face (x, y) [m]: its footprint, unaffected by a tilt."""
    from hrp2_description.quaternion import quat_xyzw_to_matrix
    q = pose.orientation
    r = quat_xyzw_to_matrix([q.x, q.y, q.z, q.w])
    c = np.array([pose.position.x, pose.position.y, pose.position.z])
    return (c - half_height * r[:, 2])[:2]


def box_measurements(bag: dict) -> dict:
    """Displacement of the box's footprint (bottom-face centre x, y [m], yaw [rad]) from the
    start to the end and after each sequence (when the controller leaves 'settle'), and the
    largest tilt; all from the sim's box pose."""
    objs = bag['/scene/object']
    if not objs:
        return {}
    first, last = objs[0].pose, objs[-1].pose
    half = first.position.z          # the box stands flat on the floor at the start
    origin = _bottom_centre(first, half)
    t = np.array([header_seconds(m) for m in objs])
    state_t, phases = phase_at(bag)

    def moved(pose) -> dict:
        d = _bottom_centre(pose, half) - origin
        return {'x': float(d[0]), 'y': float(d[1]),
                'yaw': _wrap(_yaw(pose.orientation) - _yaw(first.orientation))}
    after = []
    for i in range(1, len(phases)):
        if phases[i - 1] == 'settle' and phases[i] != 'settle':
            k = int(np.clip(np.searchsorted(t, state_t[i]), 0, len(objs) - 1))
            after.append({**moved(objs[k].pose), 'tilt_deg': _tilt_deg(objs[k].pose.orientation)})
    tilts = [_tilt_deg(m.pose.orientation) for m in objs[::10]]
    return {'displacement': moved(last), 'after_each_sequence': after,
            'max_tilt_deg': max(tilts), 'final_tilt_deg': _tilt_deg(last.orientation),
            'min_centre_z_m': min(m.pose.position.z for m in objs[::10]),
            'start_centre': [first.position.x, first.position.y, first.position.z]}


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def grasp_forces(bag: dict, set_point: float) -> dict:
    """Wrist normal forces (the sim's F/T sensors) while the box is held, per hand: mean and
    RMS error over the raw samples; min/max of the 20-sample mean (the paper's filter), over
    the whole hold and over the robot motion phase ('step') alone."""
    state_t, phases = phase_at(bag)
    out = {}
    for side, sign in (('l', 1.0), ('r', -1.0)):
        msgs = bag[f'/ft/{side}_wrist']
        t = np.array([header_seconds(m) for m in msgs])
        f = np.array([sign * m.wrench.force.y for m in msgs])
        held = _held_mask(t, state_t, phases)
        if not held.any():
            out[side] = None
            continue
        smooth = np.convolve(f, np.ones(20) / 20.0, mode='same') if len(f) >= 20 else f
        stepping = _held_mask(t, state_t, phases, ('step',))
        x = f[held]
        out[side] = {'mean_n': float(x.mean()), 'rms_error_n': float(np.sqrt(np.mean(
            (x - set_point) ** 2))), 'min_n': float(smooth[held].min()),
            'max_n': float(smooth[held].max()),
            'min_motion_phase_n': float(smooth[stepping].min()) if stepping.any() else None,
            'held_s': float(held.sum() * CONTROL_PERIOD_S)}
    return out


def balancing_point_errors(bag: dict) -> dict:
    """The controller's static balancing point against its reference while the box is held
    (all held phases; and apart: the sequences, and the robot motion phase's steps), and how
    far the hand forces shifted the CoM reference."""
    _, phases = phase_at(bag)
    sequences, stepping, shifts = [], [], []
    for s, ph in zip(bag['/wbc/state'], phases):
        if ph in HELD_PHASES:
            ref = s.balancing_point_reference
            error = math.hypot(s.static_balancing_point.x - ref.x,
                               s.static_balancing_point.y - ref.y)
            (stepping if ph == 'step' else sequences).append(error)
            shifts.append(math.hypot(s.balance_shift.x, s.balance_shift.y))
    held = sequences + stepping
    return {'sbp_error_max_m': max(held, default=None),
            'sbp_error_max_sequences_m': max(sequences, default=None),
            'sbp_error_max_stepping_m': max(stepping, default=None),
            'sbp_error_mean_m': float(np.mean(held)) if held else None,
            'sbp_error_p95_m': float(np.percentile(held, 95)) if held else None,
            'balance_shift_max_m': max(shifts, default=None)}


def steps_taken(bag: dict) -> int:
    """Single-support swings of the robot motion phases (from the controller's phases and
    support polygon size: a step phase with one sole in the polygon)."""
    count, single = 0, False
    for s in bag['/wbc/state']:
        now = s.phase == 'step' and len(s.support_polygon) <= 4
        if now and not single:
            count += 1
        single = now
    return count


def plan_summary(bag: dict) -> dict | None:
    """The recorded /pivot/plan_summary (the last one), or None."""
    msgs = bag['/pivot/plan_summary']
    return json.loads(msgs[-1].data) if msgs else None


def grasp_set_point(bag: dict) -> float:
    """The grip force set point of the run [N], from its recorded plan summary."""
    summary = plan_summary(bag)
    return float(summary['parameters']['grasp_force']) if summary else PAPER_GRASP_FORCE


def measure(bag: dict) -> dict:
    """The physical numbers of a pivot run from its bag alone (what ``report.json`` holds and
    ``replay.py --check`` re-derives): run statistics (robot–box contacts other than the
    palms, fall, the CoM margin measured against the sole–floor contacts), the box's
    footprint after each sequence and at the end, its tilt, both grasp forces from the
    wrist sensors, the balancing point against its reference, the steps taken, and the rigid
    prediction the plan summary recorded."""
    from hrp2_tasks.run_statistics import run_statistics
    out = run_statistics(bag, 'robot_object', allowed_geoms=PALM_GEOMS)
    box = box_measurements(bag)
    out['object_displacement_m'] = box.get('displacement')
    out['object_after_each_sequence'] = box.get('after_each_sequence')
    out['object_max_tilt_deg'] = box.get('max_tilt_deg')
    out['object_final_tilt_deg'] = box.get('final_tilt_deg')
    out['object_min_centre_z_m'] = box.get('min_centre_z_m')
    forces = grasp_forces(bag, grasp_set_point(bag))
    out['grasp_force'] = forces
    held = [f for f in forces.values() if f]
    out['grasp_force_mean_n'] = sum(f['mean_n'] for f in held) / len(held) if held else None
    out['grasp_force_rms_error_n'] = max(f['rms_error_n'] for f in held) if held else None
    out['grasp_force_min_n'] = min(f['min_n'] for f in held) if held else None
    stepping = [f['min_motion_phase_n'] for f in held if f['min_motion_phase_n'] is not None]
    out['grasp_force_min_motion_phase_n'] = min(stepping) if stepping else None
    out.update(balancing_point_errors(bag))
    out['steps_taken'] = steps_taken(bag)
    summary = plan_summary(bag)
    if summary:
        out['predicted_displacement_m'] = summary['predicted_displacement']
        out['predicted_after_each_sequence'] = summary['predicted_after_each_sequence']
    return out


def figures(bag: dict, out_dir: str | Path) -> list[str]:
    """Write pivot_footprints.png, pivot_grasp_forces.png and pivot_balance.png (from the bag
    alone); their paths."""
    from hrp2_tasks.run_statistics import measured_com_margin
    balance = measured_com_margin(bag, every=1)   # every state: the report's minimum
    set_point = grasp_set_point(bag)
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from pivot_manager.pivot_geometry import Box
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    summary = plan_summary(bag)
    objs = bag['/scene/object']
    state_t, phases = phase_at(bag)
    if objs and summary:
        width, depth, height = summary['box_size']
        fig, ax = plt.subplots(figsize=(6, 6))
        t = np.array([header_seconds(m) for m in objs])
        picks = [0] + [int(np.clip(np.searchsorted(t, state_t[i]), 0, len(objs) - 1))
                       for i in range(1, len(phases))
                       if phases[i - 1] == 'settle' and phases[i] != 'settle'] + [len(objs) - 1]
        from hrp2_description.quaternion import quat_xyzw_to_matrix
        for j, k in enumerate(picks):
            p = objs[k].pose
            box = Box(width, depth, height, quat_xyzw_to_matrix(
                [p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]),
                np.array([p.position.x, p.position.y, p.position.z]))
            c = box.bottom_corners()
            c = np.vstack([c, c[:1]])
            label = 'measured, start' if j == 0 else ('measured, end' if j == len(picks) - 1
                                                        else f'measured, after sequence {j}')
            ax.plot(c[:, 1], c[:, 0], '-', lw=1.5, label=label)
        for j, b in enumerate(summary['boxes'][1:]):
            box = Box.flat(width, depth, height, b['centre'][0], b['centre'][1], b['yaw'])
            c = box.bottom_corners()
            c = np.vstack([c, c[:1]])
            ax.plot(c[:, 1], c[:, 0], 'k--', lw=0.8,
                    label='rigid prediction' if j == 0 else None)
        ax.invert_xaxis()
        ax.set_aspect('equal')
        ax.set_xlabel('y [m] (the robot stands below, facing up)')
        ax.set_ylabel('x [m] (forward)')
        ax.set_title('Box footprint from above (cf. paper Fig. 5)', fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        path = out_dir / 'pivot_footprints.png'
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(str(path))
    fig, ax = plt.subplots(figsize=(8, 4))
    for side, sign, colour in (('l', 1.0, 'tab:blue'), ('r', -1.0, 'tab:orange')):
        msgs = bag[f'/ft/{side}_wrist']
        t = np.array([header_seconds(m) for m in msgs])
        f = np.array([sign * m.wrench.force.y for m in msgs])
        if len(f) >= 20:
            f = np.convolve(f, np.ones(20) / 20.0, mode='same')
        ax.plot(t, f, color=colour, lw=0.8, label=f'{side} wrist (20-sample mean)')
    ax.axhline(set_point, color='k', ls='--', lw=0.8, label=f'set point {set_point:.0f} N')
    _shade_phases(ax, state_t, phases)
    ax.set_xlabel('simulated time [s]')
    ax.set_ylabel('grasp normal force [N]')
    ax.legend(fontsize=7)
    fig.tight_layout()
    path = out_dir / 'pivot_grasp_forces.png'
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(str(path))
    if len(balance['times']):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        states = bag['/wbc/state']
        st = np.array([header_seconds(s) for s in states])
        sbp = np.array([[s.static_balancing_point.x, s.static_balancing_point.y]
                        for s in states])
        lo = np.array([[min((v.x for v in s.support_polygon), default=np.nan),
                        min((v.y for v in s.support_polygon), default=np.nan)] for s in states])
        hi = np.array([[max((v.x for v in s.support_polygon), default=np.nan),
                        max((v.y for v in s.support_polygon), default=np.nan)] for s in states])
        for i, label in enumerate(('x [m]', 'y [m]')):
            axes[i].fill_between(st, lo[:, i], hi[:, i], color='tab:green', alpha=0.25,
                                 label='support polygon (controller)')
            axes[i].plot(balance['times'], balance['coms'][:, i], 'k', lw=1,
                         label='CoM (measured state)')
            axes[i].plot(st, sbp[:, i], color='tab:red', lw=0.8,
                         label='static balancing point')
            axes[i].set_ylabel(label)
        axes[0].legend(fontsize=7)
        axes[2].plot(balance['times'], balance['margins'] * 1000, color='tab:purple')
        axes[2].axhline(0.0, color='r', lw=0.8)
        axes[2].set_ylabel('CoM margin [mm]')
        axes[2].set_xlabel('simulated time [s]')
        axes[0].set_title(f'CoM inside the measured support polygon (min margin '
                          f'{balance["margins"].min() * 1000:.1f} mm)', fontsize=9)
        fig.tight_layout()
        path = out_dir / 'pivot_balance.png'
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(str(path))
    return written


def _shade_phases(ax, times: np.ndarray, phases: list[str]) -> None:
    colours = {'incline': '#dde', 'rotate': '#ded', 'lower': '#edd', 'step': '#eed'}
    start = 0
    for i in range(1, len(phases) + 1):
        if i == len(phases) or phases[i] != phases[start]:
            c = colours.get(phases[start])
            if c:
                ax.axvspan(times[start], times[i - 1], color=c, lw=0)
            start = i
