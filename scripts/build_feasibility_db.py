#!/usr/bin/env python3
"""Rebuild the feasibility database (Guan et al. 2005) and its figures.

Optimises h_max for every depth 0..0.30 m every 10 mm, shallow to deep, each depth started
from the one before (its starts spread over the processes), then re-solves from its deeper
neighbour any depth whose h_max came out below it (≈11 min on two processes here); prints
progress, writes the JSON data file shipped with feasibility_service and
two PNG figures: h_max vs depth with the paper's point (50 mm, 242.1 mm) marked, and the
critical moments for 50 mm drawn over the obstacle. --ablation instead prints h_max(50 mm)
with each modelling choice undone in turn (a markdown table; nothing is written).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402

PAPER_DEPTH, PAPER_H_MAX = 0.050, 0.2421  # paper §V-A


def plot(db: dict, out_dir: Path) -> list[Path]:
    """Write the two figures; returns their paths."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np
    from feasibility_service.optimisation import (
        SolverSettings, obstacle_polygon, postures_from)
    from feasibility_service.sagittal_model import build_sagittal_model, leg_polygons
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = db['depths']
    w = np.array([r['depth'] for r in rows]) * 1000
    h = np.array([r['h_max'] for r in rows]) * 1000
    fig, ax = plt.subplots(figsize=(6, 4))
    found = np.array([r['variables'] is not None for r in rows])
    ax.plot(w[found], h[found], 'o-', ms=3, label='this model: h_max(depth)')
    if not found.all():
        ax.axvline(w[~found][0], color='tab:gray', ls='--',
                   label=f'from {w[~found][0]:.0f} mm: no posture set (the step is too long)')
    ax.plot([PAPER_DEPTH * 1000], [PAPER_H_MAX * 1000], 'r*', ms=14,
            label='paper: 242.1 mm at 50 mm')
    ax.plot([50], [150], 'ks', ms=7, label='paper\'s obstacle 50 x 150 mm')
    ax.set_xlabel('obstacle depth [mm]')
    ax.set_ylabel('max steppable height [mm]')
    ax.grid(True, alpha=0.3)
    ax.legend()
    ax.set_title('Feasibility of stepping over (HRP-2-like model)')
    fig.tight_layout()
    p1 = out_dir / 'feasibility_hmax_vs_depth.png'
    fig.savefig(p1, dpi=120)
    plt.close(fig)

    m = build_sagittal_model()
    row = min(rows, key=lambda r: abs(r['depth'] - PAPER_DEPTH))
    settings = SolverSettings(**db['metadata']['solver_settings'])
    postures = postures_from(row['variables'], row['depth'], m, settings)
    titles = {'F2': 'F2: front foot at f2', 'A': 'A: front leg crossing',
              'F3': 'F3: front foot at f3', 'L': 'L: landing', 'D': 'D: double support',
              'T': 'T: take-off', 'G2': 'G2: rear foot at f2', 'B': 'B: rear leg crossing',
              'G3': 'G3: rear foot at f3'}
    fig, axes = plt.subplots(3, 3, figsize=(12, 11), sharex=True, sharey=True)
    obstacle = obstacle_polygon(row['depth'], row['h_max'], row['obstacle_distance'])
    for ax, name in zip(axes.flat, titles):
        posture = postures[name]
        ax.fill(*zip(*obstacle), color='tab:red', alpha=0.6, label='obstacle (h_max)')
        for role, leg, color in (('support', posture.support, 'tab:blue'),
                                 ('swing', posture.swing, 'tab:green')):
            for box, poly in leg_polygons(m, leg).items():
                ax.fill(*zip(*poly), color=color, alpha=0.35,
                        label=f'{role} leg' if box == 'thigh' else None)
            pts = [leg.hip, leg.knee_point, leg.ankle]
            ax.plot(*zip(*pts), 'o-', color=color)
        ax.axhline(0.0, color='k', lw=1)
        ax.set_aspect('equal')
        ax.set_title(titles[name])
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel('x [m] (rear ankle at 0)')
    for ax in axes[:, 0]:
        ax.set_ylabel('z [m]')
    axes[0, 0].legend(loc='upper left', fontsize=8)
    fig.suptitle(f'Critical moments of the executed step-over, depth '
                 f'{row["depth"] * 1000:.0f} mm: h_max {row["h_max"] * 1000:.1f} mm, step '
                 f'{row["step_length"] * 1000:.0f} mm')
    fig.tight_layout()
    p2 = out_dir / 'feasibility_postures_50mm.png'
    fig.savefig(p2, dpi=120)
    plt.close(fig)
    return [p1, p2]


def ablation(depth: float, starts: int) -> list[tuple[str, float | None]]:
    """h_max at ``depth`` with each modelling choice of the database undone in turn, then
    all together: what each one costs against the paper's figure."""
    import dataclasses
    from feasibility_service.optimisation import (
        MOMENTS, FeasibilityError, SolverSettings, maximise_height)
    from feasibility_service.sagittal_model import build_sagittal_model
    from hrp2_description.robot_model import joint_limits
    m = build_sagittal_model()
    base = SolverSettings(starts=starts)
    sole = (m.foot_front + m.foot_back) / 2.0
    urdf_thigh = dataclasses.replace(m, hip_limits=joint_limits('l_hip_pitch'))
    no_covers = dataclasses.replace(m, boxes={
        k: dataclasses.replace(b, half_x=1e-4, half_z=1e-4) if k.startswith(('knee', 'ankle'))
        else b for k, b in m.boxes.items()})
    undo = {
        'the landing and the take-off (L, T)': ({'moments': tuple(
            n for n in MOMENTS if n not in 'LT')}, None),
        'the swing feet at f2 and f3 (F2, F3, G2, G3)': ({'moments': tuple(
            n for n in MOMENTS if n[0] not in 'FG')}, None),
        'the CoM where the planner holds it (instead: anywhere over the sole, 10 mm in)': (
            {'com_bias': 0.0, 'com_tolerance': sole - base.com_margin}, None),
        "x_o free with the front heel 15 mm from the far face, as the planner's x_o search "
        "(instead: x_o by eq. (1), the heel x'' = 30 mm from it)": (
            {'x_o_by_eq1': True, 'front_heel_gap': base.gap_x}, None),
        'the 15 mm clearance (instead: 10 mm)': ({'clearance_margin': 0.01}, None),
        'the thigh at most horizontal (instead: the URDF hip limit, -125 deg)': ({}, urdf_thigh),
        'the knee and ankle covers': ({}, no_covers),
    }
    rows = []

    def solve(label, changes, model):
        try:
            r = maximise_height(depth, model or m, dataclasses.replace(base, **changes))
            rows.append((label, r.h_max))
        except FeasibilityError:
            rows.append((label, None))
        print(f'  {label}: {rows[-1][1] * 1000 if rows[-1][1] else float("nan"):.1f} mm',
              flush=True)
    solve('as built (every choice below)', {}, None)
    for label, (changes, model) in undo.items():
        solve(f'without {label}', changes, model)
    # a freedom rather than a restriction: undone alone, and kept in the row below
    solve('without the upper body leaning forward in phase 3 (instead: upright)',
          {'lean_phase3': 0.0}, None)
    every = {k: v for changes, _ in undo.values() for k, v in changes.items()}
    every['moments'] = tuple(n for n in MOMENTS if n in 'ADB')
    solve('without all of them (the critical postures A, B, D alone)', every,
          dataclasses.replace(urdf_thigh, boxes=no_covers.boxes))
    return rows


def main() -> None:
    """CLI entry point."""
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--out', default=None,
                        help='database file (default: src/feasibility_service/data/'
                             'feasibility_db.json, the shipped one)')
    parser.add_argument('--figures', default=None,
                        help='directory for the PNGs (default: docs/figures)')
    parser.add_argument('--processes', type=int, default=2, help='worker processes [2]')
    parser.add_argument('--starts', type=int, default=10,
                        help='multi-start guesses at the first depth [10]')
    parser.add_argument('--plot-only', action='store_true',
                        help='only redraw the figures from the existing database')
    parser.add_argument('--ablation', action='store_true',
                        help='instead of building: h_max at 50 mm depth with each modelling '
                             'choice undone in turn (what each costs against the paper\'s '
                             '242.1 mm); writes nothing')
    args = parser.parse_args()
    if args.starts < 1 or args.processes < 1:
        parser.error('--starts and --processes must be at least 1')
    project_env.ensure()
    os.environ.setdefault('OMP_NUM_THREADS', '1')
    import json
    from feasibility_service.database import build_database, save_database
    from feasibility_service.optimisation import SolverSettings
    if args.ablation:
        print(f'h_max at {PAPER_DEPTH * 1000:.0f} mm depth, each modelling choice undone in '
              f'turn ({args.starts} starts each):', flush=True)
        rows = ablation(PAPER_DEPTH, args.starts)
        built = rows[0][1]
        print('| model | h_max(50 mm) | vs as built | vs paper (242.1 mm) |\n|---|---|---|---|')
        for label, h in rows:
            print(f'| {label} | {h * 1000:.1f} mm | {(h - built) * 1000:+.1f} mm | '
                  f'{(h / PAPER_H_MAX - 1) * 100:+.0f} % |' if h else
                  f'| {label} | no posture set | — | — |')
        return
    root = project_env.REPO_ROOT
    out = Path(args.out) if args.out else root / 'src/feasibility_service/data/feasibility_db.json'
    figures = Path(args.figures) if args.figures else root / 'docs' / 'figures'
    if args.plot_only:
        db = json.loads(out.read_text())
    else:
        print(f'building the feasibility database with {args.processes} processes', flush=True)
        t0 = time.perf_counter()
        db = build_database(SolverSettings(starts=args.starts), processes=args.processes)
        save_database(db, out)
        print(f'wrote {out} ({len(db["depths"])} depths) in {time.perf_counter() - t0:.1f} s')
    for path in plot(db, figures):
        print(f'wrote {path}')
    row = min(db['depths'], key=lambda r: abs(r['depth'] - PAPER_DEPTH))
    print(f'h_max at {row["depth"] * 1000:.0f} mm: {row["h_max"] * 1000:.1f} mm '
          f'(paper: {PAPER_H_MAX * 1000:.1f} mm)')


if __name__ == '__main__':
    main()
