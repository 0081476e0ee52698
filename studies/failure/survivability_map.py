"""The survivability map: which failures leave a FEASIBLE allocation, per allocator.

    table = survivability(Scenario.paper(), ["sqp", "socp:cone=inscribed", "qp:backend=daqp"])
    table.frame          # one row per (map, point, failure set, allocator)
    table.summary()      # per (map, failure set, allocator): points, feasible, exact_only, ...
    table.write(out)     # survivability.csv, survivability_summary.csv, figures/

Three maps of allocation problems (10)-(13), each solved with the failed agents OUT of
service (``active`` False, their force exactly zero):

- ``helix``: the wrench a perfect controller asks on the reference (zero tracking error, so
  ``LoadController.wrench`` at the reference pose: feed-forward only) at ``helix_samples``
  instants of one helix turn, at the reference attitude;
- ``acceleration``: the load level, no torque, the force ``m (a + g e3)`` with ``a = a_h
  (cos h, sin h, 0) + a_v e3`` over ``horizontal`` x ``vertical`` (m/s^2), for each heading
  ``h`` (degrees from the load's body x axis towards its y axis);
- ``attitude``: the hover force ``m g e3``, no torque, the load at ``rolls`` x ``pitches``
  (degrees).

The sphere (12) is world-vertical and the ropes' sets turn with the load's yaw, so only the
BODY-frame direction of a horizontal acceleration matters: the last two maps are at yaw 0,
the body axes along the world's. ``m`` is the controllers' model mass (what the loop asks).

Failure sets (``failure_sets``): ``()`` (none, the intact reference), each single agent, and
each pair when ``n > 4`` (with four ropes a pair leaves two, which carry no general wrench).
Agents are numbered from 0 as in ``Scenario.failures``; ``ropes`` labels them from 1 as the
time-series columns ``F{i}`` do.

Every problem is solved from a cold start (``Allocator.reset()``: no point depends on the
order of the grid), with the scenario's sphere, tie-break and force bound
(``Scenario.rope_force_bound()``: with ``allocation.force_limit = "thrust"`` the thrust
margin ``(1 - thrust_reserve) max_thrust - m_q g``). ``feasible`` = the allocator's status is
found (optimal or inaccurate); a tie point inside the sphere makes (12) meaningless there:
status ``ill-posed``, not feasible.

Reading it. ``sqp`` solves the exact non-convex program (its ``infeasible`` is a LOCAL
certificate). ``socp`` (inscribed or linearized cones) and ``qp`` (polyhedral cones) keep
each rope in a convex subset of its feasible set: INNER approximations, so whatever they
find also satisfies the exact constraints (``certified``: checked against the original
(10)-(13) and bound), and where one reports infeasible while ``sqp`` finds forces
(``exact_only``) the approximation gives up a wrench the ropes could carry. ``pinv`` keeps
only (10) and the bound (``constraint_set = "equality"``): not an inner approximation.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from allocation import AllocationError, AllocationProblem, make_allocator
from dynamics.rotations import rotation

from ..errors import ScenarioError
from ..files import write_csv
from ..loop.allocators import check_allocators
from ..scenario.model import Scenario
from .survivability_grid import (
    MapPoint,
    SurvivabilityGrid,
    agents_label,
    check_failure_sets,
    default_failure_sets,
    map_points,
)

MAPS = ("helix", "acceleration", "attitude")
INNER_SETS = ("inscribed", "linearized", "polyhedral")
"""``constraint_set`` values of the inner approximations of (12)-(13)."""
EXACT_SET = "original"
CERTIFY_TOLERANCE = 1e-3
"""Relative to ``max(1, |wrench|_inf)``: violations of the ORIGINAL (10)-(13) and bound up
to this (sqp's ``inaccurate`` level) still certify forces as feasible."""
CSV = "survivability.csv"
SUMMARY_CSV = "survivability_summary.csv"
COLUMNS = ("map_name", "point", "t", "heading_deg", "a_h", "a_v", "roll_deg", "pitch_deg",
           "agents", "ropes", "n_failed", "allocator", "allocator_label", "constraint_set",
           "status", "feasible", "certified", "max_force", "objective", "force_bound",
           "force_residual", "torque_residual", "force_achieved", "torque_achieved",
           "fx", "fy", "fz", "tx", "ty", "tz")
"""``survivability.csv``'s columns: the map (``map_name``) and its coordinates (NaN where
they do not apply; t in s, accelerations in m/s^2, angles in degrees), the failure set
(``agents`` from 0, ``ropes`` from 1, ``"none"`` for the intact set), the allocator, its
status and verdict,
the largest ``|F_i|`` of the forces found (N), the (14) objective, the bound used (N, NaN
when unbounded), how much of the wrench the answer delivers -- ``force_residual`` (N) and
``torque_residual`` (N m), the norms of (10)'s miss, and ``force_achieved`` = ``1 -
|f_res| / |f|``, ``torque_achieved`` = ``1 - |tau_res| / max(|tau|, |f| r)`` (``r`` the
tie points' largest reach: a hover wrench asks no torque, so its miss is measured against
the moment the asked force makes at the tie points), both clipped to [0, 1] -- for every
answer the loop would fly (found or ``degraded``, the prioritised wrench: force first, then
torque), NaN otherwise; and the wrench asked (world frame, N and
N m)."""




@dataclasses.dataclass(frozen=True)
class _SetTask:
    """One failure set's share of the map (picklable: runs in a worker)."""

    index: int
    agents: tuple[int, ...]
    allocators: tuple[str, ...]
    scenario: dict[str, Any]
    points: tuple[MapPoint, ...]


def _solve_set(task: _SetTask) -> list[dict[str, Any]]:
    """Every point of ``task`` with every allocator, cold-started: the rows of the table."""
    scenario = Scenario.from_dict(task.scenario, "")
    tie = scenario.load.tie_point_array()
    a = scenario.allocation
    bound = scenario.rope_force_bound()
    active = np.ones(scenario.n, dtype=bool)
    active[list(task.agents)] = False
    rows: list[dict[str, Any]] = []
    for spec in task.allocators:
        solver = make_allocator(spec)
        for point in task.points:
            solver.reset()
            row = {"map_name": point.map, "point": point.index, **dict(point.coords),
                   "agents": agents_label(task.agents), "ropes": agents_label(task.agents, 1),
                   "n_failed": len(task.agents), "allocator": spec,
                   "allocator_label": solver.label,
                   "constraint_set": str(getattr(solver, "constraint_set", "")),
                   "force_bound": math.nan if bound is None else float(bound),
                   **dict(zip(("fx", "fy", "fz"), point.force, strict=True)),
                   **dict(zip(("tx", "ty", "tz"), point.torque, strict=True))}
            try:
                problem = AllocationProblem(tie, rotation(np.array(point.attitude)),
                                            np.array(point.force), np.array(point.torque),
                                            a.sphere_height, a.sphere_radius, bound, active,
                                            scenario.tie_break_weight(),
                                            scenario.allocation_priority())
            except AllocationError:
                row.update(status="ill-posed", feasible=False, certified=False,
                           max_force=math.nan, objective=math.nan, **_achieved(None, None))
                rows.append(row)
                continue
            result = solver.solve(problem)
            found = bool(result.found)
            certified = False
            if found:
                scale = CERTIFY_TOLERANCE * max(1.0, float(np.abs(problem.wrench).max()))
                certified = bool(result.violations.within(scale, scale))
            flown = found or str(result.status) == "degraded"
            row.update(status=str(result.status), feasible=found, certified=certified,
                       max_force=float(np.linalg.norm(result.forces, axis=1).max())
                       if found else math.nan,
                       objective=float(result.objective) if found else math.nan,
                       **_achieved(problem, result.forces if flown else None))
            rows.append(row)
    return rows


def _min(values: pd.Series) -> float:
    return float(values.min()) if values.notna().any() else math.nan


def _mean(values: pd.Series) -> float:
    return float(values.mean()) if values.notna().any() else math.nan


def _achieved(problem: AllocationProblem | None, forces: np.ndarray | None) -> dict[str, float]:
    """The residual columns of ``COLUMNS`` for ``forces`` ``(n, 3)`` (NaN without any)."""
    if problem is None or forces is None:
        return dict.fromkeys(("force_residual", "torque_residual", "force_achieved",
                              "torque_achieved"), math.nan)
    forces = np.asarray(forces, dtype=float)
    force_miss = float(np.linalg.norm(forces.sum(axis=0) - problem.force))
    torque_miss = float(np.linalg.norm(np.cross(problem.arms, forces).sum(axis=0)
                                       - problem.torque))

    def share(miss: float, size: float) -> float:
        return 1.0 if size == 0.0 else float(min(max(1.0 - miss / size, 0.0), 1.0))

    force = float(np.linalg.norm(problem.force))
    reach = float(np.linalg.norm(problem.arms, axis=1).max())
    torque = max(float(np.linalg.norm(problem.torque)), force * reach)
    return {"force_residual": force_miss, "torque_residual": torque_miss,
            "force_achieved": share(force_miss, force),
            "torque_achieved": share(torque_miss, torque)}


@dataclasses.dataclass(frozen=True, eq=False)
class SurvivabilityMap:
    """What ``survivability`` computed: ``frame`` (``COLUMNS``), the inputs, and ``exact``
    (the label of the allocator that solves the original program, or ``None``)."""

    frame: pd.DataFrame
    scenario: Scenario
    allocators: tuple[str, ...]
    failure_sets: tuple[tuple[int, ...], ...]
    grid: SurvivabilityGrid

    @property
    def exact(self) -> str | None:
        """The first allocator whose constraint set is the original one (sqp), or None."""
        rows = self.frame[self.frame.constraint_set == EXACT_SET]
        return str(rows.allocator.iloc[0]) if len(rows) else None

    @property
    def inner(self) -> list[str]:
        """The allocators that are inner approximations (socp cones, qp polyhedra)."""
        rows = self.frame[self.frame.constraint_set.isin(INNER_SETS)]
        return list(dict.fromkeys(rows.allocator))

    def compared(self) -> pd.DataFrame:
        """``frame`` with ``exact_feasible`` (the exact allocator's verdict at the same point
        and failure set) and, for the inner approximations, ``agreement``: ``both`` /
        ``neither`` feasible, ``exact_only`` (the approximation gives up a wrench the exact
        program carries), ``inner_only`` (the exact solver missed a point the approximation
        proves feasible: it should not happen), ``ill-posed``; ``""`` for the other
        allocators and without an exact one. ``exact_status``: the exact allocator's status
        there (an ``inaccurate`` answer may be no answer: at the edge of what (10) and (13)
        allow its forces grow without bound)."""
        frame = self.frame.copy()
        exact = self.exact
        if exact is None:
            frame["exact_feasible"] = np.nan
            frame["exact_status"] = ""
            frame["agreement"] = ""
            return frame
        ref = frame[frame.allocator == exact].set_index(["map_name", "point", "agents"])
        key = pd.MultiIndex.from_frame(frame[["map_name", "point", "agents"]])
        exact_ok = ref.feasible.reindex(key).to_numpy(dtype=bool)
        frame["exact_status"] = ref.status.reindex(key).to_numpy()
        mine = frame.feasible.to_numpy(dtype=bool)
        agreement = np.where(mine & exact_ok, "both",
                             np.where(exact_ok, "exact_only",
                                      np.where(mine, "inner_only", "neither")))
        agreement = np.where(frame.status.to_numpy() == "ill-posed", "ill-posed", agreement)
        compared = frame.constraint_set.isin(INNER_SETS).to_numpy()
        agreement = np.where(compared, agreement, "")
        frame["exact_feasible"] = exact_ok
        frame["agreement"] = agreement
        return frame

    def summary(self) -> pd.DataFrame:
        """Per (map, failure set, allocator): ``points``, ``feasible``, ``ill_posed``,
        ``certified`` counts, ``feasible_fraction``, for the inner approximations against
        the exact allocator ``exact_only`` (what it refuses that the exact one carries),
        ``exact_only_optimal`` (of those, where the exact answer is ``optimal``) and
        ``inner_only`` counts (NaN otherwise), and how much of the wrench the flown answers
        deliver: ``degraded`` count, ``force_achieved_min``, ``torque_achieved_mean`` and
        ``_min`` (over the points with an answer; NaN without any)."""
        frame = self.compared()
        rows = []
        keys = ["map_name", "agents", "ropes", "allocator"]
        for key, group in frame.groupby(keys, sort=False):
            has_exact = self.exact is not None and group.constraint_set.iloc[0] in INNER_SETS
            rows.append({
                **dict(zip(keys, key, strict=True)),
                "constraint_set": group.constraint_set.iloc[0],
                "points": len(group),
                "feasible": int(group.feasible.sum()),
                "ill_posed": int((group.status == "ill-posed").sum()),
                "certified": int(group.certified.sum()),
                "feasible_fraction": float(group.feasible.mean()),
                "exact_only": int((group.agreement == "exact_only").sum())
                if has_exact else math.nan,
                "exact_only_optimal": int(((group.agreement == "exact_only")
                                           & (group.exact_status == "optimal")).sum())
                if has_exact else math.nan,
                "inner_only": int((group.agreement == "inner_only").sum())
                if has_exact else math.nan,
                "degraded": int((group.status == "degraded").sum()),
                "force_achieved_min": _min(group.force_achieved),
                "torque_achieved_mean": _mean(group.torque_achieved),
                "torque_achieved_min": _min(group.torque_achieved),
            })
        return pd.DataFrame(rows)

    def write(self, folder: str | os.PathLike[str], figures: bool = True) -> list[Path]:
        """``survivability.csv``, ``survivability_summary.csv`` and (``figures``) the heat
        maps of ``studies.plots.failure`` into ``folder``; returns the paths written."""
        out = Path(folder)
        paths = [write_csv(out / CSV, self.frame), write_csv(out / SUMMARY_CSV, self.summary())]
        if figures:
            from ..plots.failure import write_survivability_figures

            paths += write_survivability_figures(out / "figures", self.compared(),
                                                 self.exact)
        return paths


def survivability(scenario: Scenario, allocators: Sequence[str] = ("sqp",), *,
                  grid: SurvivabilityGrid | None = None,
                  failure_sets: Sequence[Sequence[int]] | None = None, dask: Any = None,
                  jobs: int = 1, progress: Callable[[int, int], None] | None = None
                  ) -> SurvivabilityMap:
    """The survivability map of ``scenario`` for ``allocators`` (specs); see the module
    docstring. ``failure_sets``: agent tuples (default ``default_failure_sets(n)``); ``dask``
    and ``jobs`` as in ``studies.batch.executors.make_executor`` (one task per failure set);
    ``progress(done, total)`` after each failure set."""
    from ..batch.executors import make_executor

    if not isinstance(scenario, Scenario):
        raise ScenarioError("scenario", type(scenario).__name__, "must be a Scenario")
    grid = SurvivabilityGrid() if grid is None else grid
    if not isinstance(grid, SurvivabilityGrid):
        raise ScenarioError("grid", grid, "must be a SurvivabilityGrid")
    specs = check_allocators(allocators)
    n = scenario.n
    sets = default_failure_sets(n) if failure_sets is None else check_failure_sets(
        failure_sets, n)
    executor = make_executor(dask, jobs)
    points = tuple(map_points(scenario, grid))
    data = scenario.to_dict()
    tasks = [_SetTask(k, agents, specs, data, points) for k, agents in enumerate(sets)]
    results: dict[int, list[dict[str, Any]]] = {}
    with executor:
        for task, rows, exc in executor.map_unordered(_solve_set, tasks):
            if exc is not None:
                raise exc
            results[task.index] = rows
            if progress is not None:
                progress(len(results), len(tasks))
    rows = [row for k in range(len(tasks)) for row in results[k]]
    frame = pd.DataFrame([{c: row.get(c, math.nan) for c in COLUMNS} for row in rows],
                         columns=list(COLUMNS))
    return SurvivabilityMap(frame, scenario, specs, sets, grid)


def load_survivability(folder: str | os.PathLike[str]) -> pd.DataFrame:
    """``survivability.csv`` of a folder, agent labels as strings."""
    return pd.read_csv(Path(folder) / CSV, dtype={"agents": str, "ropes": str})


def print_progress(enabled: bool = True) -> Callable[[int, int], None] | None:
    """A ``progress`` callback drawing a tqdm bar on stderr over the failure sets."""
    if not enabled:
        return None
    from tqdm import tqdm

    bar = tqdm(desc="survivability", unit="failure set", file=sys.stderr, delay=1.0,
               dynamic_ncols=True)

    def update(done: int, total: int) -> None:
        bar.total = total
        bar.update(done - bar.n)
        if done == total:
            bar.close()

    return update


__all__ = ["COLUMNS", "MAPS", "MapPoint", "SurvivabilityGrid", "SurvivabilityMap",
           "agents_label", "check_failure_sets", "default_failure_sets",
           "load_survivability", "map_points", "survivability"]
