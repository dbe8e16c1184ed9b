"""The feasibility database: depth → h_max, step length, waist x/z; height → max depth.

Built offline by :func:`build_database` (``scripts/build_feasibility_db.py``), shipped as a
JSON data file with metadata (the URDF hash, solver settings, date), looked up online by
linear interpolation. A database computed for another model is refused.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import time
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from feasibility_service.optimisation import (
    FeasibilityError, FeasibilityResult, SolverSettings, initial_guesses, maximise_height)
from feasibility_service.sagittal_model import build_sagittal_model

DEPTH_STEP = 0.01            # [m] database grid spacing (issue: <= 10 mm)
MAX_DEPTH = 0.30             # [m]
FEASIBILITY_MARGIN = 0.005   # [m] served as feasible iff h <= h_max(w) - margin
DATA_FILE = 'feasibility_db.json'
FORMAT_VERSION = 1
WARM_PERTURBATION = 0.02  # [m or rad] spread of the extra warm starts around the neighbour


class DatabaseModelMismatch(RuntimeError):
    """The database was computed for a different URDF."""


class QueryError(ValueError):
    """A request outside what the database can answer (says which value and the range)."""


@dataclasses.dataclass(frozen=True)
class FeasibilityAnswer:
    """Answer to (depth, height); lengths in [m]."""

    feasible: bool
    max_height_for_depth: float
    max_depth_for_height: float
    step_length_vo1: float
    step_length_vo2: float
    waist_x_vo1: float
    waist_z_vo1: float
    waist_x_vo2: float
    waist_z_vo2: float
    message: str = ''
    obstacle_distance_vo1: float = math.nan   # not in the CheckFeasibility response
    obstacle_distance_vo2: float = math.nan


def default_path() -> Path:
    """The shipped database: installed share directory, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        path = Path(get_package_share_directory('feasibility_service')) / 'data' / DATA_FILE
        if path.is_file():
            return path
    except (ImportError, LookupError, ValueError):
        pass
    return Path(__file__).resolve().parents[1] / 'data' / DATA_FILE


def _solve(args: tuple[float, list, dict]) -> dict | None:
    """Worker: optimise one depth from the given initial guesses; None if infeasible."""
    depth, starts, settings_dict = args
    t0 = time.perf_counter()
    try:
        result = maximise_height(depth, settings=SolverSettings(**settings_dict),
                                 only_starts=np.array(starts))
    except FeasibilityError:
        return None
    return _row(result, time.perf_counter() - t0)


def _row(r: FeasibilityResult, seconds: float) -> dict:
    return {'depth': r.depth, 'h_max': r.h_max, 'step_length': r.step_length,
            'obstacle_distance': r.obstacle_distance, 'waist_x': r.waist_x,
            'waist_z': r.waist_z, 'active_constraints': list(r.active_constraints),
            'variables': list(r.variables), 'time_s': seconds}


def build_database(settings: SolverSettings = SolverSettings(), processes: int = 2,
                   depths: list[float] | None = None, verbose: bool = True) -> dict:
    """Optimise every depth of the grid, shallow to deep, each warm-started from the last.

    The first depth gets the full multi-start; later ones start from the previous optimum
    and perturbed copies of it. The starts of a depth are spread over ``processes``.

    Returns:
        The database as a JSON-ready dictionary.
    """
    from hrp2_description.robot_model import urdf_hash
    if depths is None:
        depths = [round(i * DEPTH_STEP, 6) for i in range(int(round(MAX_DEPTH / DEPTH_STEP)) + 1)]
    build_start = time.perf_counter()
    settings_dict = dataclasses.asdict(settings)
    rng = np.random.default_rng(settings.seed)
    model = build_sagittal_model()
    rows: list[dict] = []
    warm = None

    def around(variables: list) -> np.ndarray:
        """An optimum and perturbed copies of it: one start per process."""
        x = np.asarray(variables)
        return np.array([x] + [x + WARM_PERTURBATION * rng.standard_normal(len(x))
                               for _ in range(processes - 1)])

    def best_of(pool, depth: float, guesses: np.ndarray) -> dict | None:
        """The best feasible optimum from the guesses, spread over the processes."""
        jobs = [(depth, chunk.tolist(), settings_dict)
                for chunk in np.array_split(guesses, processes) if len(chunk)]
        found = [r for r in pool.map(_solve, jobs) if r is not None]
        return max(found, key=lambda r: r['h_max']) if found else None

    with get_context('spawn').Pool(processes) as pool:
        for depth in depths:
            depth = float(depth)
            t0 = time.perf_counter()
            # a full multi-start where no neighbour exists, else around the neighbour's optimum
            guesses = initial_guesses(depth, model, settings) if warm is None else around(warm)
            best = best_of(pool, depth, guesses)
            if best is not None:
                best['time_s'] = time.perf_counter() - t0
                warm = best['variables']
            else:
                best = {'depth': depth, 'h_max': 0.0, 'step_length': 0.0,
                        'obstacle_distance': 0.0, 'waist_x': 0.0, 'waist_z': 0.0,
                        'active_constraints': [], 'variables': None,
                        'time_s': time.perf_counter() - t0, 'note': 'no feasible posture found'}
            rows.append(best)
            if verbose:
                print(f'  depth {depth * 1000:5.0f} mm: h_max {best["h_max"] * 1000:6.1f} mm, '
                      f'step {best["step_length"] * 1000:5.0f} mm, {best["time_s"]:.1f} s',
                      flush=True)
        # repair pass, deep to shallow: a shallower box is never harder to step over, so
        # where h_max rises with depth the shallower optimum was a local one; re-solve it from
        # its deeper neighbour's optimum
        for i in range(len(rows) - 2, -1, -1):
            deeper = rows[i + 1]
            if deeper['variables'] is None or rows[i]['h_max'] >= deeper['h_max'] - 1e-4:
                continue
            t0 = time.perf_counter()
            best = best_of(pool, rows[i]['depth'], around(deeper['variables']))
            if best is not None and best['h_max'] > rows[i]['h_max']:
                best['time_s'] = rows[i]['time_s'] + time.perf_counter() - t0
                if verbose:
                    print(f'  depth {best["depth"] * 1000:5.0f} mm: h_max '
                          f'{rows[i]["h_max"] * 1000:6.1f} -> {best["h_max"] * 1000:6.1f} mm '
                          f'(re-solved from the deeper neighbour)', flush=True)
                rows[i] = best
    heights, max_depths = _invert(rows)
    return {
        'format_version': FORMAT_VERSION,
        'metadata': {
            'model_hash': urdf_hash(),
            'solver_settings': dataclasses.asdict(settings),
            'date': datetime.datetime.now(datetime.timezone.utc).isoformat(timespec='seconds'),
            'build_time_s': time.perf_counter() - build_start,
            'processes': processes,
            'warm_perturbation': WARM_PERTURBATION,
            'feasibility_margin_m': FEASIBILITY_MARGIN,
            'method': 'Guan et al. 2005 critical postures, SLSQP multi-start',
        },
        'depths': rows,
        'heights': heights,
        'max_depth_for_height': max_depths,
    }


def _invert(rows: list[dict]) -> tuple[list[float], list[float]]:
    """Height grid → largest depth whose h_max reaches it (on the decreasing envelope)."""
    rows = [r for r in rows if r['variables'] is not None]   # depths with a posture set
    w = np.array([r['depth'] for r in rows])
    h = np.array([r['h_max'] for r in rows])
    envelope = np.maximum.accumulate(h[::-1])[::-1]  # h_max is non-increasing in depth
    heights = np.round(np.arange(0.0, envelope[0] + 1e-9, 0.005), 6)
    max_depths = []
    for target in heights:
        ok = np.nonzero(envelope >= target)[0]
        i = ok[-1]
        if i + 1 < len(w) and envelope[i] > envelope[i + 1]:
            frac = (envelope[i] - target) / (envelope[i] - envelope[i + 1])
            max_depths.append(float(w[i] + min(1.0, frac) * (w[i + 1] - w[i])))
        else:
            max_depths.append(float(w[i]))
    return heights.tolist(), max_depths


def save_database(db: dict, path: Path) -> None:
    """Write the database JSON."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(db, indent=1))


class FeasibilityDatabase:
    """Interpolating look-ups into a built database.

    Args:
        db: the dictionary of :func:`build_database`.
        expected_model_hash: refuse a database built for another URDF (None: no check).

    Raises:
        DatabaseModelMismatch: with a message that says to rebuild.
    """

    def __init__(self, db: dict, expected_model_hash: str | None = None) -> None:
        found = db['metadata']['model_hash']
        if expected_model_hash is not None and found != expected_model_hash:
            raise DatabaseModelMismatch(
                f'the feasibility database was computed for model {found[:12]}..., but the '
                f'current URDF is {expected_model_hash[:12]}...; rebuild it with '
                f'scripts/build_feasibility_db.py')
        self.db = db
        self.grid = (float(db['depths'][0]['depth']), float(db['depths'][-1]['depth']))
        # look-ups interpolate between depths with a posture set; deeper than the last of
        # them nothing is feasible (h_max 0)
        rows = [r for r in db['depths'] if r['variables'] is not None]
        self.depths = np.array([r['depth'] for r in rows])
        self.h_max = np.array([r['h_max'] for r in rows])
        self.step = np.array([r['step_length'] for r in rows])
        self.x_o = np.array([r['obstacle_distance'] for r in rows])
        self.waist_x = np.array([r['waist_x'] for r in rows])
        self.waist_z = np.array([r['waist_z'] for r in rows])
        self.heights = np.array(db['heights'])
        self.max_depth = np.array(db['max_depth_for_height'])
        self.margin = db['metadata'].get('feasibility_margin_m', FEASIBILITY_MARGIN)

    @classmethod
    def load(cls, path: Path | None = None, check_model: bool = True) -> FeasibilityDatabase:
        """Load the shipped (or given) database, checking it matches the current URDF."""
        from hrp2_description.robot_model import urdf_hash
        path = path or default_path()
        if not path.is_file():
            raise FileNotFoundError(f'no feasibility database at {path}; build it with '
                                    f'scripts/build_feasibility_db.py')
        return cls(json.loads(path.read_text()), urdf_hash() if check_model else None)

    def _at(self, values: np.ndarray, depth: float) -> float:
        return float(np.interp(depth, self.depths, values))

    def max_height(self, depth: float) -> float:
        """h_max(w) [m]; 0 deeper than the deepest depth with a posture set."""
        return self._at(self.h_max, depth) if depth <= self.depths[-1] + 1e-9 else 0.0

    def max_depth_for(self, height: float) -> float:
        """Largest depth steppable at this height [m]."""
        return float(np.interp(height, self.heights, self.max_depth))

    def query(self, depth: float, height: float) -> FeasibilityAnswer:
        """Feasibility of a (depth, height) box with the VO1/VO2 numbers of the paper.

        Raises:
            QueryError: NaN, negative, or outside the grid (says which, and the range).
        """
        lo, hi = self.grid
        for name, value in (('depth', depth), ('height', height)):
            if not math.isfinite(value):
                raise QueryError(f'{name} is {value}; it must be a finite number of metres')
            if value <= 0.0 and not (name == 'depth' and value == 0.0):
                raise QueryError(f'{name} = {value} m; it must be > 0')
        if not lo <= depth <= hi:
            raise QueryError(f'depth = {depth} m is outside the database ({lo}..{hi} m)')
        h_top = float(self.heights[-1])
        h_max = self.max_height(depth)
        if height > h_top:
            return self._answer(False, depth, height, h_max, 0.0,
                                f'height {height:.3f} m exceeds the highest steppable obstacle '
                                f'({h_top:.3f} m at any depth)')
        w_max = self.max_depth_for(height)
        feasible = height <= h_max - self.margin
        message = (f'feasible: h = {height:.3f} m <= h_max({depth:.3f} m) = {h_max:.3f} m '
                   f'- margin {self.margin:.3f} m' if feasible else
                   f'infeasible: h = {height:.3f} m > h_max({depth:.3f} m) = {h_max:.3f} m '
                   f'- margin {self.margin:.3f} m (max depth at this height '
                   f'{w_max:.3f} m)')
        if depth > self.depths[-1] + 1e-9:
            message += (f'; no obstacle deeper than {self.depths[-1]:.3f} m can be stepped '
                        f'over (the step it needs is longer than the legs span)')
        return self._answer(feasible, depth, height, h_max, w_max, message)

    def _answer(self, feasible: bool, depth: float, height: float, h_max: float,
                w_max: float, message: str) -> FeasibilityAnswer:
        return FeasibilityAnswer(
            feasible=feasible, max_height_for_depth=h_max, max_depth_for_height=w_max,
            step_length_vo1=self._at(self.step, depth), step_length_vo2=self._at(self.step, w_max),
            waist_x_vo1=self._at(self.waist_x, depth), waist_z_vo1=self._at(self.waist_z, depth),
            waist_x_vo2=self._at(self.waist_x, w_max), waist_z_vo2=self._at(self.waist_z, w_max),
            obstacle_distance_vo1=self._at(self.x_o, depth),
            obstacle_distance_vo2=self._at(self.x_o, w_max), message=message)

