"""The rope-force allocation problem of the paper's Section 4, (10)-(15) (NOTES section 3).

Find rope forces ``F_i`` (``(n, 3)``, world frame, the force each rope applies to the LOAD)
such that

    sum_i F_i = f,   sum_i (R p_i) x F_i = tau                       (10), world frame
    <a_i, F_i>^2 <= |F_i|^2 (|a_i|^2 - r^2),  a_i = R p_i - r_o e3   (11)-(12)
    F_i . e3 >= 0                                                    (13)
    |F_i| <= max_force_i (optional),  F_i = 0 for inactive ropes
    |F_ih| <= tan(carrier_tilt) (carrier_lift + F_iz)  (optional: the carrier cone)
    minimising sum_i |F_i|  (+ tie_break / 2 sum_i |F_i|^2)          (14)-(15)
                (+ lie_weight / 2 sum_i |F_i - (u_i . F_i) u_i|^2)  (optional: the ropes' lie)
    |F_i - (u_i . F_i) u_i| <= tan(lie_angle) u_i . F_i      (optional: the lie cone)

The optional ``tie_break`` (1/N, default 0: the paper's program verbatim) adds a small
strictly convex term. It matters because (14) is DEGENERATE for symmetric layouts: with the
paper's four corners, any split of the load between the two diagonal pairs costs the same,
so the optimum is a whole segment, and a solver's answer slides along it as the wrench
changes (in the closed loop a rope goes slack within seconds). The tie-break picks the
balanced point of that segment and changes (14) by a second-order amount elsewhere.

(12) says the line through the tie point along ``F_i`` misses the sphere of radius ``r``
centred ``r_o`` above the load's centre of mass (world vertical).

The optional LIE term (``lying`` ``u_i``, unit vectors, with ``lie_weight`` 1/N) prices the
part of each force ACROSS the direction its rope lies along now. Not in the paper: on elastic
ropes a force is realised by the quad-rotor placing its rope, and turning a rope's force by
1 N across a 6 N pull moves its quad-rotor 3 m at 20 m, while changing its size by 1 N moves
it 1 cm at 100 N/m; the term lets the allocation prefer the sizes. It is convex, changes
nothing when the ropes already lie along the answer, and only the exact program minimises it
(the prioritised wrench's stages, ``pinv`` and ``socp:backend=cvxpy`` ignore it).

The optional LIE CONE (``lying`` with ``lie_angle``, rad) is the hard form: each rope's force
within ``lie_angle`` of the direction its rope lies along now (a convex cone that contains
``F_i = 0``: a rope may always go slack). Not in the paper: after a cut on elastic ropes a
survivor's allocated direction wandered 40-110 degrees from its rope (the solver's answer
for a near-slack rope), a direction its quad-rotor never reached, so the rope pulled nothing
of what was allocated and the load's wrench went unrealised for seconds. With the cone each
answer is one the ropes can give within a few samples of flight. ``sqp``, ``socp`` and ``qp``
keep it (with their rate limits' machinery), and so does the prioritised wrench; ``pinv``
keeps no cone and ignores it, as it ignores (12).

The problem is data: it
validates itself on construction, precomputes what every allocator needs, and measures any
candidate's objective and violations. Allocators (``allocation.base``) solve it. A closed
loop derives each sample's problem from the run's with ``updated``, which can rewrite in
place a problem it made before and the loop is done with (``into``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from .errors import AllocationError
from .priority_settings import check_priority
from .problem_geometry import (
    _ILL_POSED,
    _NOT_FINITE,
    _NOT_ROTATION,
    _geometry,
    cross_rows,
    equality_rows,
    sphere_misses,
    wrench_residual,
)
from .problem_inputs import _array, _bounds, _mask, _scalar
from .violations import Violations, _max0, batch_violations

E3 = np.array([0.0, 0.0, 1.0])
_EYE = np.eye(3)


def _directions(value: object, n: int) -> np.ndarray:
    """``lying`` as read-only unit rows ``(n, 3)`` (``AllocationError`` naming the field)."""
    arr = _array("lying", value, 2)
    if arr.shape != (n, 3):
        raise AllocationError("lying", value, f"has shape {arr.shape}, expected ({n}, 3)")
    norms = np.sqrt(np.einsum("ij,ij->i", arr, arr))
    if np.any(norms <= SLACK_FORCE):
        raise AllocationError("lying", value, "has a zero row (a rope needs a direction)")
    out = arr / norms[:, None]
    out.setflags(write=False)
    return out
SLACK_FORCE = 1e-9
"""Newtons under which a rope counts as slack where a direction is needed."""


@dataclass(frozen=True, eq=False)
class AllocationProblem:
    """One sample's allocation problem; validated on construction (``AllocationError``).

    Parameters
    ----------
    tie_points : (n, 3)
        Tie points ``p_i`` in BODY coordinates, relative to the load's centre of mass.
    rotation : (3, 3)
        Body-to-world rotation ``R(eta)`` of the load (NOTES section 1).
    force, torque : (3,)
        World-frame wrench about the load's centre of mass that the ropes must produce.
    sphere_height : float
        ``r_o`` of (11)-(12): height of the sphere centre above the centre of mass.
    sphere_radius : float
        ``r > 0`` of (11)-(12). Every tie point must lie outside the sphere.
    max_force : None, float or (n,)
        Optional bound on each ``|F_i|`` (N, > 0); ``None`` means unbounded.
    active : None or (n,) bool
        Ropes still in service; inactive ropes must carry exactly zero force.
    tie_break : float
        Weight (1/N, >= 0) of ``1/2 sum |F_i|^2`` added to (14); see the module docstring.
        Allocators whose cost is already strictly convex (``qp``, ``pinv``) ignore it.
    priority : "exact" | "force-first"
        What an allocator answers when its program has no solution (``allocation.priority``):
        ``"exact"`` (default) reports ``infeasible``; ``"force-first"`` keeps every hard
        constraint and returns the forces closest to (10), force first, then torque, with
        status ``degraded``. A feasible program's answer is the same under both.
    carrier_tilt : None or float
        Optional bound (rad, in ``(0, pi/2)``) on the tilt a quad-rotor needs to hold its rope's
        force at rest: its thrust ``m_q g e3 + F_i`` within ``carrier_tilt`` of vertical, the
        convex CARRIER CONE ``|(F_ix, F_iy)| <= tan(carrier_tilt) (carrier_lift + F_iz)``
        (apex at ``-carrier_lift e3``). Not in the paper: without it the exact program may ask
        a survivor for a near-horizontal pull no vehicle holds upright (a redistribution
        after a cut rope). A hard constraint like (12), kept by the prioritised wrench.
    carrier_lift : float
        ``m_q g`` (N, ``>= 0``) of the carrier cone: each quad-rotor's weight.
    lying : None or (n, 3)
        Optional directions the ropes lie along now (from the tie point to the quad-rotor;
        any nonzero length, normalised here) for the lie term of the module docstring.
    lie_weight : float
        Weight (1/N, ``>= 0``) of the lie term; 0 (default) or ``lying`` None: no term.
    lie_angle : None or float
        Half-angle (rad, in ``(0, pi/2)``) of the lie cone of the module docstring: a hard
        bound on each rope's angle to ``lying``; ``None`` (default) or ``lying`` None: none.
    """

    tie_points: np.ndarray
    rotation: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    sphere_height: float
    sphere_radius: float
    max_force: float | np.ndarray | None = None
    active: np.ndarray | None = None
    tie_break: float = 0.0
    priority: str = "exact"
    carrier_tilt: float | None = None
    carrier_lift: float = 0.0
    lying: np.ndarray | None = None
    lie_weight: float = 0.0
    lie_angle: float | None = None
    # derived on construction
    arms: np.ndarray = field(init=False, repr=False)
    """``R p_i`` ``(n, 3)``: world-frame lever arms of the tie points."""
    axes: np.ndarray = field(init=False, repr=False)
    """``a_i = R p_i - r_o e3`` ``(n, 3)``: from the sphere centre to each tie point."""
    axis_norms: np.ndarray = field(init=False, repr=False)
    """``|a_i|`` ``(n,)``."""
    cone_slack: np.ndarray = field(init=False, repr=False)
    """``c_i = |a_i|^2 - r^2 > 0`` ``(n,)`` of (12)."""
    bounds: np.ndarray = field(init=False, repr=False)
    """Per-rope bound on ``|F_i|`` ``(n,)``; ``inf`` where unbounded."""
    mask: np.ndarray = field(init=False, repr=False)
    """Ropes in service ``(n,)`` bool."""
    wrench: np.ndarray = field(init=False, repr=False)
    """``(f, tau)`` ``(6,)``."""
    defect: str | None = field(init=False, repr=False, default=None)
    """Why (12) is ill-posed for this rotation (a tie point inside the sphere), or ``None``.
    Only ``updated`` leaves one (the constructor raises instead); allocators answer such a
    problem with the ``ill-posed`` status."""

    def __post_init__(self) -> None:
        pts = _array("tie_points", self.tie_points, 2)
        if pts.shape[1] != 3 or pts.shape[0] < 1:
            raise AllocationError("tie_points", self.tie_points, f"has shape {pts.shape}, "
                                  "expected (n, 3) with n >= 1")
        n = pts.shape[0]
        rot = _array("rotation", self.rotation, 2)
        if rot.shape != (3, 3):
            raise AllocationError("rotation", self.rotation, f"has shape {rot.shape}, "
                                  "expected (3, 3)")
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rot.tolist()
        det = (r00 * (r11 * r22 - r12 * r21) - r01 * (r10 * r22 - r12 * r20)
               + r02 * (r10 * r21 - r11 * r20))
        if np.abs(rot.T @ rot - _EYE).max() > 1e-6 or det <= 0:
            raise AllocationError("rotation", self.rotation, "is not a proper rotation matrix "
                                  "(R^T R = I, det R = +1)")
        force = _array("force", self.force, 1)
        torque = _array("torque", self.torque, 1)
        for name, vec in (("force", force), ("torque", torque)):
            if vec.shape != (3,):
                raise AllocationError(name, vec, f"has shape {vec.shape}, expected (3,)")
        r_o = _scalar("sphere_height", self.sphere_height)
        radius = _scalar("sphere_radius", self.sphere_radius)
        if radius <= 0:
            raise AllocationError("sphere_radius", self.sphere_radius, "must be > 0")
        bounds = _bounds(self.max_force, n)
        mask = _mask(self.active, n)
        tie_break = _scalar("tie_break", self.tie_break)
        if tie_break < 0:
            raise AllocationError("tie_break", self.tie_break, "must be >= 0")
        check_priority(self.priority)
        if self.carrier_tilt is not None:
            tilt = _scalar("carrier_tilt", self.carrier_tilt)
            if not 0.0 < tilt < 0.5 * math.pi:
                raise AllocationError("carrier_tilt", self.carrier_tilt,
                                      "must be in (0, pi/2) rad (or None: no carrier cone)")
            object.__setattr__(self, "carrier_tilt", tilt)
        lift = _scalar("carrier_lift", self.carrier_lift)
        if lift < 0:
            raise AllocationError("carrier_lift", self.carrier_lift, "must be >= 0 N")
        object.__setattr__(self, "carrier_lift", lift)
        lie_weight = _scalar("lie_weight", self.lie_weight)
        if lie_weight < 0:
            raise AllocationError("lie_weight", self.lie_weight, "must be >= 0")
        object.__setattr__(self, "lie_weight", lie_weight)
        if self.lying is not None:
            object.__setattr__(self, "lying", _directions(self.lying, n))
        if self.lie_angle is not None:
            angle = _scalar("lie_angle", self.lie_angle)
            if not 0.0 < angle < 0.5 * math.pi:
                raise AllocationError("lie_angle", self.lie_angle,
                                      "must be in (0, pi/2) rad (or None: no lie cone)")
            object.__setattr__(self, "lie_angle", angle)

        arms = pts @ rot.T
        axes = arms - r_o * E3
        norms2 = np.einsum("ij,ij->i", axes, axes)
        slack = norms2 - radius**2
        if np.any(slack <= 0):
            bad = int(np.argmax(slack <= 0))
            raise AllocationError(
                f"tie_points[{bad}]", pts[bad],
                f"lies inside the constraint sphere (|R p - r_o e3| = {np.sqrt(norms2[bad]):.4g}"
                f" <= r = {radius:.4g}): (12) is ill-posed (NOTES section 3)",
            )
        for name, value in (("tie_points", pts), ("rotation", rot), ("force", force),
                            ("torque", torque), ("arms", arms), ("axes", axes),
                            ("axis_norms", np.sqrt(norms2)), ("cone_slack", slack),
                            ("bounds", bounds), ("mask", mask),
                            ("wrench", np.concatenate([force, torque]))):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "sphere_height", r_o)
        object.__setattr__(self, "sphere_radius", radius)
        object.__setattr__(self, "tie_break", tie_break)

    # -- the update path of a closed loop ---------------------------------------------------
    def updated(self, rotation: np.ndarray, force: np.ndarray, torque: np.ndarray,
                active: np.ndarray | None = None, lying: np.ndarray | None = None,
                into: AllocationProblem | None = None) -> AllocationProblem:
        """This problem for another load ``rotation`` ``(3, 3)``, wrench ``force``, ``torque``
        ``(3,)``, ``active`` mask ``(n,)`` (``None``: every rope) and, when given, the
        ropes' ``lying`` directions ``(n, 3)`` (else this problem's), checking only these.

        The rest (tie points, sphere, bounds, tie-break) was validated when this problem was
        built and is shared. Raises ``AllocationError`` on a bad argument; a rotation that
        puts a tie point inside the sphere does NOT raise: the new problem carries the reason
        in ``defect`` (and allocators answer it with the ``ill-posed`` status).

        ``into``: a problem that an earlier ``updated`` of THIS problem returned and that the
        caller is done with (a closed loop's previous sample). Its arrays are rewritten in
        place and it is returned: no new problem or arrays are built. Whatever still refers
        to it (an ``Allocation`` that answered it) sees the new problem, so pass only a
        problem nothing else keeps. A problem that did not come from this one's ``updated``
        is left alone (a new problem is returned). On an ``AllocationError`` ``into`` is
        unchanged.
        """
        n = self.tie_points.shape[0]
        force = np.asarray(force, dtype=float)
        torque = np.asarray(torque, dtype=float)
        rot = np.asarray(rotation, dtype=float)
        if rot.shape != (3, 3) or force.shape != (3,) or torque.shape != (3,):
            if rot.shape != (3, 3):
                raise AllocationError("rotation", rotation,
                                      f"has shape {rot.shape}, expected (3, 3)")
            for name, vec in (("force", force), ("torque", torque)):
                if vec.shape != (3,):
                    raise AllocationError(name, vec, f"has shape {vec.shape}, expected (3,)")
        if active is None:
            mask = self.mask if self.all_active else np.ones(n, dtype=bool)
        else:
            mask = _mask(active, n)
            if np.array_equal(mask, self.mask):
                mask = self.mask
        # one buffer: R (3 rows), f, tau, arms, axes as the rows (5 + 2 n, 3) of its start
        # (f, tau: the wrench, one flat run), then |a_i| and the slack, written by the kernel;
        # the fields are views of a read-only view of it (the problem keeps the writable one
        # for a later ``into``)
        fields = None if into is None else into.__dict__
        if fields is not None and fields.get("_source") is self:
            buf = fields["_buffer"]  # the views of ``into`` stay: only their numbers change
        else:
            fields, buf = None, np.empty(15 + 8 * n)
        code = _geometry(self.tie_points, rot, force, torque, self.sphere_height,
                         self.sphere_radius, buf)
        if code == _NOT_FINITE:
            name = ("rotation" if not np.isfinite(rot).all() else
                    "force" if not np.isfinite(force).all() else "torque")
            raise AllocationError(name, {"rotation": rotation, "force": force,
                                         "torque": torque}[name], "contains NaN or infinity")
        if code == _NOT_ROTATION:
            raise AllocationError("rotation", rotation, "is not a proper rotation matrix "
                                  "(R^T R = I, det R = +1)")
        if fields is not None:  # in place: what depends on the old numbers goes
            new = into
            fields.pop("equality_matrix", None)  # cached: recomputed on demand
            if mask is not fields["mask"]:  # and so are these (kept for the same mask)
                fields.pop("bounded", None)
                fields.pop("all_active", None)
                if mask is not self.mask:
                    mask.setflags(write=False)
            fields["lying"] = self.lying  # unless given below
        else:
            readable = buf.view()
            readable.setflags(write=False)  # and so every view of it
            rows = readable[:15 + 6 * n].reshape(5 + 2 * n, 3)
            new = object.__new__(AllocationProblem)
            fields = new.__dict__
            fields.update(self.__dict__)
            fields.pop("equality_matrix", None)  # cached: recomputed on demand
            if mask is not self.mask:  # and so are these (kept for the same mask)
                fields.pop("bounded", None)
                fields.pop("all_active", None)
                mask.setflags(write=False)
            # item by item: no keyword dict built for an update call
            fields["rotation"], fields["force"], fields["torque"] = rows[:3], rows[3], rows[4]
            fields["arms"], fields["axes"] = rows[5:5 + n], rows[5 + n:]
            fields["axis_norms"] = readable[15 + 6 * n:15 + 7 * n]
            fields["cone_slack"], fields["wrench"] = readable[15 + 7 * n:], readable[9:15]
            fields["_buffer"], fields["_source"] = buf, self  # for a later ``into``
        fields["mask"], fields["active"] = mask, None if active is None else mask
        fields["defect"] = None
        if lying is not None:
            fields["lying"] = _directions(lying, n)
        if code >= _ILL_POSED:
            bad = code - _ILL_POSED
            norm = fields["axis_norms"][bad]
            fields["defect"] = (
                f"tie_points[{bad}] lies inside the constraint sphere (|R p - r_o e3| = "
                f"{norm:.4g} <= r = {self.sphere_radius:.4g}): (12) is ill-posed "
                "(NOTES section 3)")
        return new

    def __getstate__(self) -> dict:
        """The fields for a copy or a pickle, without the buffer ``updated`` keeps for a
        later ``into``: a copy's arrays are not views of it, so no copy is rewritten in
        place (``into`` builds a new problem for it)."""
        state = dict(self.__dict__)
        state.pop("_buffer", None)
        state.pop("_source", None)
        return state

    # -- sizes and matrices ----------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of ropes."""
        return self.tie_points.shape[0]

    @cached_property
    def bounded(self) -> bool:
        """Whether any active rope has a finite bound on ``|F_i|``."""
        return bool(np.any(np.isfinite(self.bounds[self.mask])))

    @cached_property
    def all_active(self) -> bool:
        """Whether every rope is in service."""
        return bool(self.mask.all())

    @cached_property
    def equality_matrix(self) -> np.ndarray:
        """``A`` ``(6, 3n)`` of (10): ``A @ forces.ravel() == wrench``."""
        mat = np.empty((6, self.n, 3))
        equality_rows(self.arms, mat)  # compiled: problem_geometry
        mat = mat.reshape(6, 3 * self.n)
        mat.setflags(write=False)
        return mat

    # -- measuring candidates --------------------------------------------------------------
    def objective(self, forces: np.ndarray) -> float:
        """``sum_i |F_i|`` (14), N (without the tie-break: the paper's measure)."""
        forces = self._forces(forces)
        return float(np.sqrt(np.einsum("ij,ij->i", forces, forces)).sum())

    def cost(self, forces: np.ndarray) -> float:
        """What the exact program minimises: (14) plus ``tie_break / 2 sum |F_i|^2`` plus the
        lie term when there is one."""
        forces = self._forces(forces)
        sq = np.einsum("ij,ij->i", forces, forces)
        value = float(np.sqrt(sq).sum() + 0.5 * self.tie_break * sq.sum())
        blocks = self.lie_blocks()
        if blocks is not None:
            value += 0.5 * float(np.einsum("ki,kij,kj->", forces, blocks, forces))
        return value

    @property
    def has_lie(self) -> bool:
        """Whether the problem has a lie term (``lying`` given and ``lie_weight > 0``)."""
        return self.lying is not None and self.lie_weight > 0.0

    @property
    def has_lie_cone(self) -> bool:
        """Whether the problem has a lie cone (``lying`` given and ``lie_angle`` set)."""
        return self.lying is not None and self.lie_angle is not None

    def lie_miss(self, forces: np.ndarray) -> np.ndarray:
        """Per-rope distance (N) of ``F_i`` outside the lie cone ``(n,)``; ``<= 0`` inside
        (zeros without a lie cone): ``cos(a) |F_i - (u_i . F_i) u_i| - sin(a) u_i . F_i``."""
        forces = self._forces(forces)
        if not self.has_lie_cone:
            return np.zeros(self.n)
        along = np.einsum("ij,ij->i", forces, self.lying)
        across = np.linalg.norm(forces - along[:, None] * self.lying, axis=1)
        return math.cos(self.lie_angle) * across - math.sin(self.lie_angle) * along

    def lie_blocks(self) -> np.ndarray | None:
        """The lie term's Hessian blocks ``lie_weight (I - u_i u_i^T)`` ``(n, 3, 3)`` (the
        term is ``1/2 sum_i F_i^T B_i F_i``), zero for ropes out of service; ``None`` when
        the problem has no lie term."""
        if not self.has_lie:
            return None
        u = self.lying
        blocks = self.lie_weight * (_EYE[None] - np.einsum("ki,kj->kij", u, u))
        blocks[~self.mask] = 0.0
        return blocks

    def residual(self, forces: np.ndarray) -> np.ndarray:
        """``(sum F_i - f, sum (R p_i) x F_i - tau)`` ``(6,)`` of (10)."""
        out = np.empty(6)
        wrench_residual(self.arms, np.ascontiguousarray(self._forces(forces)), self.wrench,
                        out)  # compiled: problem_geometry
        return out

    def sphere_miss(self, forces: np.ndarray) -> np.ndarray:
        """Per-rope perpendicular miss of (12), N ``(n,)``: ``(r/|a|)|F| - |a/|a| x F|``.

        Negative means satisfied with room to spare; see ``Violations.sphere``.
        """
        out = np.empty(self.n)
        sphere_misses(self.axes, self.axis_norms, self.sphere_radius,
                      np.ascontiguousarray(self._forces(forces)), out)  # problem_geometry
        return out

    @property
    def carrier_slope(self) -> float | None:
        """``tan(carrier_tilt)``, or ``None`` without a carrier cone."""
        return None if self.carrier_tilt is None else math.tan(self.carrier_tilt)

    def carrier_miss(self, forces: np.ndarray) -> np.ndarray:
        """Per-rope distance (N) of ``F_i`` outside the carrier cone ``(n,)``; ``<= 0`` inside
        (zeros without a carrier cone). The cone's half-angle is ``carrier_tilt``, so the
        distance is ``cos(t) |F_h| - sin(t) (carrier_lift + F_z)``."""
        forces = self._forces(forces)
        if self.carrier_tilt is None:
            return np.zeros(self.n)
        horizontal = np.hypot(forces[:, 0], forces[:, 1])
        return (math.cos(self.carrier_tilt) * horizontal
                - math.sin(self.carrier_tilt) * (self.carrier_lift + forces[:, 2]))

    def carrier_tilts(self, forces: np.ndarray) -> np.ndarray:
        """The static tilt (rad) each quad-rotor needs to hold ``forces`` ``(n, 3)``:
        ``atan2(|F_h|, carrier_lift + F_z)`` ``(n,)``."""
        forces = self._forces(forces)
        return np.arctan2(np.hypot(forces[:, 0], forces[:, 1]),
                          self.carrier_lift + forces[:, 2])

    def line_clearance(self, forces: np.ndarray) -> np.ndarray:
        """Per-rope distance (m) from the sphere to the line along ``F_i``, minus ``r``.

        ``(n,)``; NaN for slack ropes (no line). Positive means (12) holds.
        """
        forces = self._forces(forces)
        mags = np.sqrt(np.einsum("ij,ij->i", forces, forces))
        out = np.full(self.n, np.nan)
        taut = mags > SLACK_FORCE
        dist = np.linalg.norm(cross_rows(self.axes[taut], forces[taut]), axis=1) / mags[taut]
        out[taut] = dist - self.sphere_radius
        return out

    def violations(self, forces: np.ndarray) -> Violations:
        """How far ``forces`` ``(n, 3)`` are from the ORIGINAL constraints (10)-(13)."""
        forces = self._forces(forces)
        mags = np.sqrt(np.einsum("ij,ij->i", forces, forces))
        active, inactive = self.mask, ~self.mask
        return Violations(
            equality=float(np.abs(self.residual(forces)).max()),
            sphere=_max0(self.sphere_miss(forces)[active]),
            upward=_max0(-forces[active, 2]),
            bound=_max0((mags - self.bounds)[active]),
            inactive=_max0(mags[inactive]),
        )

    def infeasibility_certificate(self, tol: float = 1e-9) -> str | None:
        """A cheap EXACT test: a reason why no forces can satisfy (10)-(13), or ``None``.

        ``None`` does not prove feasibility (the set is non-convex); a string proves
        infeasibility: no rope in service while a wrench is asked; a net downward force
        (ropes only pull upward, (13)); a force larger than all bounds together.
        """
        wrench = self.wrench.tolist()
        biggest = max(map(abs, wrench))
        scale = tol * max(1.0, biggest)
        if not self.all_active and not self.mask.any():
            if biggest > scale:
                return "no rope in service, but a non-zero wrench is asked"
            return None
        if wrench[2] < -scale:
            return f"net downward force f_z = {wrench[2]:.6g} N: ropes only pull upward (13)"
        if self.bounded:
            capacity = float(self.bounds[self.mask].sum())
            size = math.sqrt(wrench[0] ** 2 + wrench[1] ** 2 + wrench[2] ** 2)
            if size > capacity * (1.0 + tol) + scale:
                return (f"|f| = {size:.6g} N exceeds the sum of the force bounds of the ropes "
                        f"in service ({capacity:.6g} N)")
        return None

    def _forces(self, forces: np.ndarray) -> np.ndarray:
        arr = np.asarray(forces, dtype=float)
        if arr.shape != (self.n, 3):
            raise AllocationError("forces", forces, f"has shape {arr.shape}, "
                                  f"expected ({self.n}, 3)")
        return arr


# ``cross_rows`` and ``batch_violations`` were defined here; importable from here still
__all__ = ["E3", "SLACK_FORCE", "AllocationProblem", "Violations", "batch_violations",
           "cross_rows"]
