"""Step-over results from a recorded run: measured clearance and figures (ROS-free).

Reads the run's MCAP bag (``mcap_ros2``, schemas from the bag itself):

* the measured clearance: every recorded robot state (``/joint_states`` + ``/odom``) is put
  into the MuJoCo scene with the recorded obstacle and ``mj_geomDistance`` measures every
  robot geom against the obstacle box (the real 3-D distance, not the plan's sagittal one);
* figures like the paper's Fig. 6 (X–Z foot paths, feet drawn at the control points, the
  obstacle as a rectangle) and Fig. 7 (x, z and α of both feet against time), and the CoM
  against the support polygon over time.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hrp2_description.quaternion import quat_xyzw_pitch, quat_xyzw_yaw
from hrp2_tasks.stamps import header_seconds


TOPICS = ('/joint_states', '/odom', '/wbc/state', '/stepover/plan', '/stepover/plan_summary',
          '/scene/obstacle', '/sim/contacts')


def read_bag(path: str | Path) -> dict:
    """The topics a step-over report needs, as lists of messages (time-ordered)."""
    from hrp2_tasks.run_statistics import read_topics
    return read_topics(path, TOPICS)


def measure(bag: dict) -> dict:
    """The physical numbers of a step-over run from its bag alone (what ``report.json``
    holds and ``replay.py --check`` re-derives): run statistics (contacts, fall, the CoM
    margin measured against the sole–floor contacts), the clearance measured in MuJoCo at
    every recorded state and where both heels end."""
    from hrp2_description.robot_model import robot_geometry
    from hrp2_tasks.run_statistics import run_statistics
    out = run_statistics(bag)
    clearance = measured_clearance(bag)
    out['min_clearance_m'] = clearance['min_clearance_m']
    out['min_clearance_at'] = {'time_s': clearance['time_s'], 'geom': clearance['geom'],
                               'states_checked': clearance['samples']}
    out['min_clearance_source'] = ('measured: recorded states in MuJoCo, mj_geomDistance of '
                                   'every robot geom to the box')
    ankles = measured_ankles(bag, every=50)
    if len(ankles['left']) and len(ankles['right']):
        back = robot_geometry().foot_back
        out['final_heel_x_m'] = {k: float(v[-1, 1] - back) for k, v in ankles.items()}
    return out


def measured_clearance(bag: dict, every: int = 1) -> dict:
    """Smallest distance of any robot geom to the obstacle over the recorded states.

    Returns:
        {'min_clearance_m', 'time_s', 'geom', 'samples'}; min_clearance_m is None without an
        obstacle or states.
    """
    import mujoco

    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.mujoco_scene import ObstacleSpec, SceneSpec, build_mujoco_scene
    if not bag['/scene/obstacle'] or not bag['/joint_states']:
        return {'min_clearance_m': None, 'time_s': None, 'geom': '', 'samples': 0}
    o = bag['/scene/obstacle'][-1]
    q = o.pose.orientation
    yaw = quat_xyzw_yaw((q.x, q.y, q.z, q.w))
    model = build_mujoco_scene(SceneSpec('stepover', obstacle=ObstacleSpec(
        depth=o.depth, height=o.height, width=o.width, x=o.pose.position.x,
        y=o.pose.position.y, yaw=yaw)))
    data = mujoco.MjData(model)
    obstacle = model.geom('obstacle').id
    robot = [g for g in range(model.ngeom) if model.body(model.geom_bodyid[g]).name
             not in ('world', 'obstacle')]
    qadr = np.array([model.joint(n).qposadr[0] for n in JOINT_NAMES])
    base = model.joint('base_free').qposadr[0]
    odom = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in bag['/odom']}
    best = (math.inf, None, '')
    samples = 0
    for js in bag['/joint_states'][::every]:
        od = odom.get((js.header.stamp.sec, js.header.stamp.nanosec))
        if od is None:
            continue
        index = {n: i for i, n in enumerate(js.name)}
        data.qpos[qadr] = [js.position[index[n]] for n in JOINT_NAMES]
        p, r = od.pose.pose.position, od.pose.pose.orientation
        data.qpos[base:base + 7] = [p.x, p.y, p.z, r.w, r.x, r.y, r.z]
        mujoco.mj_kinematics(model, data)
        samples += 1
        for g in robot:
            d = mujoco.mj_geomDistance(model, data, g, obstacle, 0.3, None)
            if d < best[0]:
                best = (d, header_seconds(js), model.geom(g).name)
    return {'min_clearance_m': float(best[0]) if samples else None, 'time_s': best[1],
            'geom': best[2], 'samples': samples}


def _sole_alpha(quat: np.ndarray) -> np.ndarray:
    """Pitch [rad] of sole quaternions (x, y, z, w) that only pitch."""
    return quat_xyzw_pitch(quat)


def figures(bag: dict, out_dir: str | Path) -> list[str]:
    """Write fig6_foot_paths.png, fig7_components.png and com_support.png; their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon, Rectangle

    from feasibility_service.sagittal_model import build_sagittal_model
    from hrp2_tasks.plan import plan_from_msg
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    if not bag['/stepover/plan'] or not bag['/stepover/plan_summary']:
        return written
    plan = plan_from_msg(bag['/stepover/plan'][-1])
    summary = json.loads(bag['/stepover/plan_summary'][-1].data)
    obstacle = summary['obstacle']
    m = build_sagittal_model()
    t = np.arange(plan.n) * plan.dt
    phase = np.array(plan.phase)
    feet = {'left': plan.left_foot, 'right': plan.right_foot}
    colours = {'left': 'tab:blue', 'right': 'tab:orange'}
    crossing = {'left': 'phase1_front_foot', 'right': 'phase3_rear_foot'}
    ankle = {}
    for name, arr in feet.items():
        alpha = _sole_alpha(arr[:, 3:])
        ankle[name] = np.column_stack([arr[:, 0] + np.sin(alpha) * m.ankle_to_sole,
                                       arr[:, 2] + np.cos(alpha) * m.ankle_to_sole, alpha])

    def foot_outline(x, z, a):
        corners = np.array([(-m.foot_back, -m.ankle_to_sole), (m.foot_front, -m.ankle_to_sole),
                            (m.foot_front, -m.ankle_to_sole + 0.03), (0.0, 0.0),
                            (-m.foot_back, -m.ankle_to_sole + 0.03)])
        c, s = math.cos(a), math.sin(a)
        return np.column_stack([x + corners[:, 0] * c + corners[:, 1] * s,
                                z - corners[:, 0] * s + corners[:, 1] * c])
    # Fig. 6: X-Z paths of the crossing feet, feet at the control points, obstacle
    fig, ax = plt.subplots(figsize=(8, 4.5))
    ax.add_patch(Rectangle((obstacle['x'] - obstacle['depth'] / 2, 0.0), obstacle['depth'],
                           obstacle['height'], color='tab:red', alpha=0.5, label='obstacle'))
    for name in ('left', 'right'):
        k = phase == crossing[name]
        a = ankle[name][k]
        ax.plot(a[:, 0], a[:, 1], color=colours[name],
                label=f'{name} ankle, {crossing[name]}')
        cp = summary['control_points'][name]['ankle_x_z_alpha']
        for i, (x, z, al) in enumerate(cp):
            ax.add_patch(Polygon(foot_outline(x, z, al), closed=True, color=colours[name],
                                 alpha=0.3))
            ax.annotate(f'f{i + 1}', (x, z), textcoords='offset points', xytext=(3, 6),
                        fontsize=8, color=colours[name])
    if bag['/joint_states']:
        measured = measured_ankles(bag)
        for name in ('left', 'right'):
            ax.plot(measured[name][:, 1], measured[name][:, 2], ':', color='k',
                    lw=0.8, label=f'{name} ankle, measured')
    ax.axhline(0.0, color='k', lw=0.5)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('z [m]')
    ax.set_title(f'Foot paths over a {obstacle["depth"] * 1000:.0f} x '
                 f'{obstacle["height"] * 1000:.0f} mm obstacle (feet at f1..f4; cf. paper Fig. 6)')
    ax.legend(fontsize=7, loc='upper left')
    fig.tight_layout()
    path = out_dir / 'fig6_foot_paths.png'
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(str(path))
    # Fig. 7: components against time during the crossings
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    for name in ('left', 'right'):
        k = phase == crossing[name]
        for i, label in enumerate(('x [m]', 'z [m]', 'alpha [rad]')):
            axes[i].plot(t[k], ankle[name][k, i], color=colours[name], label=name)
            axes[i].set_ylabel(label)
        start = float(t[k][0]) if k.any() else 0.0
        times = np.array(summary['control_points'][name]['times_s']) + start
        cp = np.array(summary['control_points'][name]['ankle_x_z_alpha'])
        for i in range(3):
            axes[i].plot(times, cp[:, i], 'o', color=colours[name], ms=4)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel('plan time [s]')
    axes[0].set_title('Ankle x, z and sole angle of the crossing feet (dots: control points; '
                      'cf. paper Fig. 7)', fontsize=9)
    fig.tight_layout()
    path = out_dir / 'fig7_components.png'
    fig.savefig(path, dpi=120)
    plt.close(fig)
    written.append(str(path))
    # CoM vs support polygon over time (measured, controller state)
    states = [s for s in bag['/wbc/state'] if s.task_id]
    if states:
        ts = np.array([header_seconds(s) for s in states])
        com = np.array([[s.com.x, s.com.y] for s in states])
        lo = np.array([[min(p.x for p in s.support_polygon), min(p.y for p in s.support_polygon)]
                       for s in states])
        hi = np.array([[max(p.x for p in s.support_polygon), max(p.y for p in s.support_polygon)]
                       for s in states])
        margin = np.array([s.com_margin for s in states])
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for i, label in enumerate(('x [m]', 'y [m]')):
            axes[i].fill_between(ts, lo[:, i], hi[:, i], color='tab:green', alpha=0.25,
                                 label='support polygon extent')
            axes[i].plot(ts, com[:, i], color='k', lw=1, label='measured CoM')
            axes[i].set_ylabel(label)
        axes[0].legend(fontsize=8)
        axes[2].plot(ts, margin * 1000, color='tab:purple')
        axes[2].axhline(0.0, color='r', lw=0.8)
        axes[2].set_ylabel('CoM margin [mm]')
        axes[2].set_xlabel('simulated time [s]')
        axes[0].set_title(f'CoM inside the support polygon (min margin '
                          f'{margin.min() * 1000:.1f} mm)', fontsize=9)
        fig.tight_layout()
        path = out_dir / 'com_support.png'
        fig.savefig(path, dpi=120)
        plt.close(fig)
        written.append(str(path))
    return written


def measured_ankles(bag: dict, every: int = 10) -> dict:
    """(t, x, z) of both ankles from the recorded joint states and base poses."""
    import pinocchio as pin

    from hrp2_description.joint_names import JOINT_NAMES
    from hrp2_description.robot_model import configuration, frame_id, load_pinocchio_model
    model = load_pinocchio_model()
    data = model.createData()
    odom = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in bag['/odom']}
    out = {'left': [], 'right': []}
    for js in bag['/joint_states'][::every]:
        od = odom.get((js.header.stamp.sec, js.header.stamp.nanosec))
        if od is None:
            continue
        index = {n: i for i, n in enumerate(js.name)}
        joints = np.array([js.position[index[n]] for n in JOINT_NAMES])
        p, r = od.pose.pose.position, od.pose.pose.orientation
        q = configuration(model, joints, (p.x, p.y, p.z), (r.x, r.y, r.z, r.w))
        pin.framesForwardKinematics(model, data, q)
        for name, frame in (('left', 'l_ankle'), ('right', 'r_ankle')):
            a = data.oMf[frame_id(model, frame)].translation
            out[name].append((header_seconds(js), a[0], a[2]))
    return {k: np.array(v).reshape(-1, 3) for k, v in out.items()}
