"""Where each lockstep tick's wall time goes, read from a recorded bag alone.

The recorder stores every message's source timestamp (the publisher's clock at the write,
MCAP ``publish_time``); sim and controller run on one machine, so the timestamps of one
tick, matched by their header stamps, lay out its critical path:

* ``controller``       ``/sim/robot_state`` (the one message the controller reads, which the
  sim publishes first) to ``/joint_commands``: delivery to the controller, its executor,
  the tick (QP, impedance, balance) and the publish.
* ``command_to_state`` ``/joint_commands`` to the next tick's ``/sim/robot_state``: delivery
  to the sim, its wake-up, five physics steps, reading and publishing the new state.
* ``tick``             the whole period, one ``/sim/robot_state`` to the next.

In parallel with the controller: ``sim_rest_out``, the sim publishing the standard topics
(``/joint_states``, ``/odom``, ``/ft/*``, ``/clock``, ``/imu``, ``/scene/object``,
``/sim/contacts``) after ``/sim/robot_state``; in parallel with the sim:
``controller_state_out``, ``/wbc/state`` after the command. A bag recorded before
``/sim/robot_state`` existed has no profile.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SIM_REST = ('/joint_states', '/odom', '/ft/l_ankle', '/ft/r_ankle', '/ft/l_wrist', '/ft/r_wrist',
            '/clock', '/imu', '/scene/object', '/sim/contacts')
TOPICS = ('/sim/robot_state', *SIM_REST, '/joint_commands', '/wbc/state')
CRITICAL_PATH = ('controller', 'command_to_state')
PARTS = (*CRITICAL_PATH, 'tick', 'sim_rest_out', 'controller_state_out')


def _stamp_ns(msg) -> int:
    stamp = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def sent_times(mcap: str | Path) -> dict[str, dict[int, int]]:
    """topic -> {header stamp [ns]: first source timestamp [ns]} for :data:`TOPICS`."""
    from mcap_ros2.reader import read_ros2_messages
    out: dict[str, dict[int, int]] = {t: {} for t in TOPICS}
    for m in read_ros2_messages(str(mcap), topics=list(TOPICS)):
        out[m.channel.topic].setdefault(_stamp_ns(m.ros_msg), m.publish_time_ns)
    return out


def tick_profile(mcap: str | Path, period_ns: int = 5_000_000) -> dict[str, np.ndarray]:
    """Durations [s] of each part of :data:`PARTS`, one per complete tick (every topic of the
    tick and the next tick's state recorded; the sim's repeated t = 0 is left out)."""
    sent = sent_times(mcap)
    parts: dict[str, list[float]] = {p: [] for p in PARTS}
    states = sent['/sim/robot_state']
    for stamp in sorted(states):
        command, wbc = sent['/joint_commands'].get(stamp), sent['/wbc/state'].get(stamp)
        if stamp == 0 or stamp + period_ns not in states or command is None or wbc is None:
            continue
        rest = [sent[t][stamp] for t in SIM_REST if stamp in sent[t]]
        start, following = states[stamp], states[stamp + period_ns]
        values = {'controller': command - start, 'command_to_state': following - command,
                  'tick': following - start,
                  'sim_rest_out': max(rest) - start if rest else 0,
                  'controller_state_out': wbc - command}
        for name, value in values.items():
            parts[name].append(value * 1e-9)
    return {name: np.array(v) for name, v in parts.items()}


def summary(profile: dict[str, np.ndarray]) -> dict[str, dict[str, float]]:
    """Median, p99 and mean [s] per part."""
    return {name: {'median_s': float(np.median(v)), 'p99_s': float(np.percentile(v, 99)),
                   'mean_s': float(v.mean()), 'n': int(v.size)}
            for name, v in profile.items() if v.size}


def format_table(profile: dict[str, np.ndarray]) -> str:
    """A markdown table of :func:`summary` in ms, with each part's share of the mean tick."""
    rows = summary(profile)
    tick = rows['tick']['mean_s']
    lines = ['| part | median [ms] | p99 [ms] | mean [ms] | share of the tick |',
             '|---|---|---|---|---|']
    for name, r in rows.items():
        share = f'{100 * r["mean_s"] / tick:.0f} %' if name in CRITICAL_PATH else \
            ('100 %' if name == 'tick' else 'in parallel')
        lines.append(f'| {name} | {r["median_s"] * 1e3:.2f} | {r["p99_s"] * 1e3:.2f} | '
                     f'{r["mean_s"] * 1e3:.2f} | {share} |')
    return '\n'.join(lines)


def plot(profile: dict[str, np.ndarray], path: str | Path, title: str = '') -> None:
    """Stacked critical path per tick over the run, and each part's distribution."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax, hist) = plt.subplots(1, 2, figsize=(13, 4.5), gridspec_kw={'width_ratios': [2, 1]})
    n = np.arange(profile['tick'].size)
    bottom = np.zeros(n.size)
    for name in CRITICAL_PATH:
        ms = profile[name] * 1e3
        ax.fill_between(n, bottom, bottom + ms, step='mid', label=name, linewidth=0)
        bottom = bottom + ms
    ax.axhline(5.0, color='k', lw=0.8, ls='--', label='5 ms (real time)')
    ax.set_xlabel('tick'), ax.set_ylabel('wall time [ms]')
    ax.set_ylim(0, max(12.0, float(np.percentile(bottom, 99)) * 1.2))
    ax.legend(loc='upper right', fontsize=8)
    ax.set_title(title or 'critical path of each lockstep tick')
    for name in PARTS:
        ms = profile[name] * 1e3
        hist.hist(ms, bins=np.linspace(0, 10, 101), histtype='step', label=name)
    hist.set_xlabel('wall time [ms]'), hist.set_ylabel('ticks'), hist.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
