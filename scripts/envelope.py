#!/usr/bin/env python3
"""Step-over envelope: where the feasibility database, the planner and the robot agree.

For a grid of (depth, height) boxes it asks, in this process, the feasibility database
(h_max for the depth, feasible or not) and the step-over planner (a plan or the refusal with
its reason, from half-sitting, the box at the scripts' default distance); then it runs a
sample of the boxes through the whole graph in MuJoCo (``scripts/stepover.py``, one graph per
box): the highest box the planner accepts at each executed depth, one 20 mm above it, and the
paper's 50 x 150 mm case. It writes into --out (new or empty):

  envelope.json   every grid point (database answer, planner answer with its reason) and every
                  executed run (success, contacts, measured clearance, report path)
  envelope.png    the database's h_max(w), the planned envelope, the grid (planned / refused),
                  the whole-graph runs (stepped over / executed but failed / refused by the
                  planner node) and the paper's point (50, 242.1)
  runs/           the executed runs' directories (report, bag, figures)

and prints one table per depth: database h_max, highest planned height, how many of the
boxes the database promises (10 mm below h_max or lower) plan, what happened to the executed
boxes, and the reason the first refused height gave; then the totals.

Example:  scripts/envelope.py --out /tmp/envelope --execute-depths 0.05,0.11
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import project_env  # noqa: E402
from run_dirs import run_dir  # noqa: E402

PAPER_CASE = (0.05, 0.15)             # the paper's executed step-over [m]
PAPER_H_MAX = (0.05, 0.2421)          # the paper's h_max for a 50 mm deep box [m]
NEAR_FACE_X = 0.375                   # scripts/stepover.py's default --distance [m]
WIDTH = 0.6                           # scripts/stepover.py's default --width [m]


def _floats(text: str, name: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(',') if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f'{name}: comma-separated numbers, got {text!r}')
    return values


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The command line, checked before anything starts."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument('--depths', default='0.02,0.05,0.08,0.11,0.14,0.17,0.20',
                        help='box depths w of the grid [m] (default 0.02 .. 0.20)')
    parser.add_argument('--height-step', type=float, default=0.01,
                        help='grid step in height [m] (default 0.01)')
    parser.add_argument('--max-height', type=float, default=0.50,
                        help='highest grid height [m] (default 0.50)')
    parser.add_argument('--execute-depths', default='0.05,0.11',
                        help='depths whose planned edge (and 20 mm above it) run through the '
                             'whole graph, comma-separated [m]; "" for none (default '
                             '0.05,0.11; the paper case always runs unless --no-paper)')
    parser.add_argument('--no-paper', action='store_true', help='do not run the paper case')
    parser.add_argument('--out', default='', help='output directory, new or empty '
                        '(default runs/<timestamp>-envelope)')
    args = parser.parse_args(argv)
    try:
        args.depths = _floats(args.depths, '--depths')
        args.execute_depths = _floats(args.execute_depths, '--execute-depths')
    except argparse.ArgumentTypeError as exc:
        parser.error(str(exc))
    if not args.depths:
        parser.error('--depths: at least one depth')
    for name, values in (('--depths', args.depths), ('--execute-depths', args.execute_depths)):
        bad = [v for v in values if not 0.0 < v <= 0.5]
        if bad:
            parser.error(f'{name}: depths must be in (0, 0.5] m, got {bad}')
    if not 0.001 <= args.height_step <= 0.1:
        parser.error(f'--height-step must be in [0.001, 0.1] m, got {args.height_step}')
    if not 0.01 <= args.max_height <= 1.0:
        parser.error(f'--max-height must be in [0.01, 1.0] m, got {args.max_height}')
    return args


def sweep(depths: list[float], heights: list[float], progress=print) -> list[dict]:
    """Database and planner answers for every (depth, height), in this process."""
    from feasibility_service.database import FeasibilityDatabase
    from hrp2_description.robot_model import half_sitting_q, load_pinocchio_model
    from hrp2_tasks.start_state import start_state_from_configuration
    from stepover_planner.planner import Obstacle, PlanningError, StepOverPlanner
    db = FeasibilityDatabase.load()
    planner = StepOverPlanner()
    start = start_state_from_configuration(half_sitting_q(load_pinocchio_model()))
    points = []
    for i, depth in enumerate(depths):
        h_max = db.max_height(depth)
        for height in heights:
            answer = db.query(depth, height)
            point = {'depth_m': depth, 'height_m': height, 'db_h_max_m': h_max,
                     'db_feasible': bool(answer.feasible), 'planned': False, 'reason': ''}
            t0 = time.perf_counter()
            try:
                plan = planner.plan(Obstacle(depth, height, WIDTH, NEAR_FACE_X + depth / 2.0),
                                    answer, start)
                point.update(planned=True, planned_clearance_m=plan.min_clearance,
                             step_length_m=plan.step_length)
            except PlanningError as exc:
                point['reason'] = str(exc)
            point['plan_s'] = time.perf_counter() - t0
            points.append(point)
        planned = [p['height_m'] for p in points if p['depth_m'] == depth and p['planned']]
        progress(f'envelope: depth {depth * 1000:.0f} mm ({i + 1}/{len(depths)}): database '
                 f'h_max {h_max * 1000:.0f} mm, planned up to '
                 f'{max(planned) * 1000 if planned else 0:.0f} mm')
    return points


def planned_edge(points: list[dict], depth: float) -> float | None:
    """The highest planned height at ``depth`` (None when nothing plans)."""
    planned = [p['height_m'] for p in points if p['depth_m'] == depth and p['planned']]
    return max(planned) if planned else None


SPARE_M = 0.01   # the consistency count: boxes the database calls feasible this far below h_max


def consistency(points: list[dict]) -> tuple[int, int]:
    """(planned, total) over the grid boxes with h <= h_max(w) - SPARE_M."""
    promised = [p for p in points if p['db_feasible']
                and p['height_m'] <= p['db_h_max_m'] - SPARE_M + 1e-9]
    return sum(p['planned'] for p in promised), len(promised)


def first_refusal(points: list[dict], depth: float) -> dict | None:
    """The lowest refused grid point above the planned edge at ``depth``."""
    edge = planned_edge(points, depth) or 0.0
    above = [p for p in points if p['depth_m'] == depth and not p['planned']
             and p['height_m'] > edge]
    return min(above, key=lambda p: p['height_m']) if above else None


def execute(depth: float, height: float, out: Path, progress=print) -> dict:
    """One box through the whole graph (scripts/stepover.py); its report's key numbers."""
    name = f'{depth * 1000:.0f}x{height * 1000:.0f}mm'
    run = out / 'runs' / name
    progress(f'envelope: executing {name} in the whole graph ...')
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve().parent / 'stepover.py'),
                           '--depth', str(depth), '--height', str(height), '--out', str(run)],
                          capture_output=True, text=True, timeout=900)
    report_path = run / 'report.json'
    if not report_path.exists():
        return {'depth_m': depth, 'height_m': height, 'success': False,
                'reason': f'stepover.py exited {proc.returncode} without a report: '
                          f'{proc.stderr.strip()[-300:]}', 'run': str(run)}
    r = json.loads(report_path.read_text())
    result = {'depth_m': depth, 'height_m': height, 'success': bool(r['success']),
              'planned': bool(r.get('planned')), 'reason': r.get('reason', ''),
              'outcome': ('stepped over' if r['success'] else
                          'executed, failed' if r.get('planned') else
                          'refused by the planner' if r.get('feasible') else
                          'refused: infeasible (database)'),
              'collisions': r.get('collisions'), 'fell': r.get('fell'),
              'min_clearance_m': r.get('min_clearance_m'),
              'planned_min_clearance_m': r.get('planned_min_clearance_m'),
              'min_com_margin_m': r.get('min_com_margin_m'), 'run': str(run),
              'wall_s': time.monotonic() - t0}
    progress(f'envelope:   {result["outcome"]}'
             f'{"" if result["success"] else ": " + result["reason"]}')
    return result


def figure(points: list[dict], runs: list[dict], path: Path) -> None:
    """Database h_max(w), the planned envelope, the grid, the executed runs, the paper."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    depths = sorted({p['depth_m'] for p in points})
    fig, ax = plt.subplots(figsize=(8, 6))
    mm = 1000.0
    h_db = [(d, next(p['db_h_max_m'] for p in points if p['depth_m'] == d)) for d in depths]
    ax.plot([d * mm for d, h in h_db if h > 0], [h * mm for d, h in h_db if h > 0], 'b-o',
            label='database h_max(w) (none deeper)')
    edges = [(d, planned_edge(points, d)) for d in depths]
    ax.plot([d * mm for d, e in edges if e is not None],
            [e * mm for d, e in edges if e is not None], 'g-s', label='planned envelope')
    for label, sel, style in (
            ('planned', lambda p: p['planned'], dict(s=6, c='g', alpha=0.4)),
            ('feasible in the database, refused by the planner',
             lambda p: p['db_feasible'] and not p['planned'], dict(s=30, c='tab:orange',
                                                                    marker='x')),
            ('infeasible in the database', lambda p: not p['db_feasible'],
             dict(s=6, c='0.75', alpha=0.4))):
        chosen = [p for p in points if sel(p)]
        ax.scatter([p['depth_m'] * mm for p in chosen], [p['height_m'] * mm for p in chosen],
                   label=label, **style)
    for outcome, marker, colour, hollow in (('stepped over', 'o', 'g', True),
                                            ('executed, failed', 'X', 'r', False),
                                            ('refused by the planner', 's', '0.4', True),
                                            ('refused: infeasible (database)', 'D', 'b', True)):
        sel = [r for r in runs if r.get('outcome') == outcome]
        if sel:
            ax.scatter([r['depth_m'] * mm for r in sel], [r['height_m'] * mm for r in sel],
                       s=90, marker=marker, facecolors='none' if hollow else colour,
                       edgecolors=colour, linewidths=2, label=f'whole graph: {outcome}',
                       zorder=5)
    ax.scatter([PAPER_H_MAX[0] * mm], [PAPER_H_MAX[1] * mm], marker='*', s=200, c='k',
               label='paper: h_max(50 mm) = 242.1 mm', zorder=6)
    top = max([h for _, h in h_db] + [PAPER_H_MAX[1]]) * mm
    ax.set_ylim(0.0, 1.25 * top)
    ax.set_xlabel('obstacle depth w [mm]'), ax.set_ylabel('obstacle height h [mm]')
    ax.set_title('step-over envelope: database vs planner vs MuJoCo')
    ax.grid(alpha=0.3), ax.legend(fontsize=8, loc='upper right')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _closest(reason: str) -> str:
    """The planner's closest attempt out of its refusal (the number that failed)."""
    if 'closest attempt: ' in reason:
        reason = reason.split('closest attempt: ', 1)[1].split('; last:', 1)[0]
    return reason[:160]


def table(points: list[dict], runs: list[dict]) -> str:
    """One markdown row per depth."""
    lines = ['| depth | database h_max | planned up to | planned / promised (h <= h_max - '
             f'{SPARE_M * 1000:.0f} mm) | executed | first refusal above the edge |',
             '|---|---|---|---|---|---|']
    for d in sorted({p['depth_m'] for p in points}):
        h_db = next(p['db_h_max_m'] for p in points if p['depth_m'] == d)
        edge = planned_edge(points, d)
        kept, promised = consistency([p for p in points if p['depth_m'] == d])
        done = [r for r in runs if abs(r['depth_m'] - d) < 1e-9]
        executed = '; '.join(
            f'{r["height_m"] * 1000:.0f} mm: ' + (
                f'stepped over, clearance {r["min_clearance_m"] * 1000:.1f} mm (planned '
                f'{r["planned_min_clearance_m"] * 1000:.1f})' if r['success'] else
                r.get('outcome', 'failed') if not r.get('planned') else
                f'executed, failed: {r["reason"][:60]}') for r in done) or '—'
        refusal = first_refusal(points, d)
        why = (f'{refusal["height_m"] * 1000:.0f} mm: {_closest(refusal["reason"])}'
               if refusal else '—')
        lines.append(f'| {d * 1000:.0f} mm | {h_db * 1000:.0f} mm | '
                     f'{f"{edge * 1000:.0f} mm" if edge is not None else "nothing"} | '
                     f'{kept} / {promised} | {executed} | {why} |')
    return '\n'.join(lines)


def main(argv: list[str] | None = None) -> int:
    """CLI entry point."""
    args = parse_args(sys.argv[1:] if argv is None else argv)
    out, problem = run_dir(args.out, 'envelope')
    if problem:
        print(f'envelope: {problem}', file=sys.stderr)
        return 2
    project_env.ensure()
    out.mkdir(parents=True, exist_ok=True)
    n = int(round(args.max_height / args.height_step))
    heights = [round((i + 1) * args.height_step, 6) for i in range(n)]
    print(f'envelope: {len(args.depths)} depths x {len(heights)} heights through the database '
          f'and the planner', flush=True)
    points = sweep(args.depths, heights, progress=lambda m: print(m, flush=True))
    boxes = [] if args.no_paper else [PAPER_CASE]
    for d in args.execute_depths:
        if d not in args.depths:
            points += sweep([d], heights, progress=lambda m: print(m, flush=True))
        edge = planned_edge(points, d)
        if edge is not None:
            boxes += [(d, edge), (d, round(edge + 0.02, 6))]
    runs = [execute(d, h, out, progress=lambda m: print(m, flush=True))
            for d, h in dict.fromkeys(boxes)]
    (out / 'envelope.json').write_text(json.dumps({'points': points, 'runs': runs}, indent=1))
    figure(points, runs, out / 'envelope.png')
    print(table(points, runs))
    kept, promised = consistency(points)
    stepped = sum(r['success'] for r in runs if r.get('planned'))
    print(f'envelope: of the {promised} grid boxes the database calls feasible with '
          f'{SPARE_M * 1000:.0f} mm to spare, {kept} plan ({100.0 * kept / max(promised, 1):.1f} '
          f'%); of the {sum(bool(r.get("planned")) for r in runs)} planned boxes run through '
          f'the whole graph, {stepped} stepped over')
    print(f'envelope: wrote {out / "envelope.json"} and {out / "envelope.png"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
