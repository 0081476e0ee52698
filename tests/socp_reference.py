"""The stored answers of ``socp:backend=cvxpy`` before it became a ``CvxpyAllocator``
subclass (``tests/reference/socp_cvxpy_answers.npz``).

``tests/test_cvxpy_allocator.py`` compares today's subclass against them to 1e-9 N: single
problems (both cones, bounds, inactive ropes, tie-break, infeasible wrenches) and a slowly
varying sequence through the warm linearised passes. The cases are built here from fixed
numbers only (no solver), so the same file can be run against any version of the code:

    .venv/bin/python -m tests.socp_reference --write
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from allocation import AllocationProblem, make_allocator
from dynamics.rotations import rotation

FILE = Path(__file__).resolve().parent / "reference" / "socp_cvxpy_answers.npz"
TIE = np.array([[2.0, 1.0, 0.2], [2.0, -1.0, 0.2], [-2.0, -1.0, 0.2], [-2.0, 1.0, 0.2]])
SPECS = ("socp:cone=inscribed,backend=cvxpy", "socp:cone=linearized,backend=cvxpy")


def _problem(force, torque=(0.0, 0.0, 0.0), eta=(0.0, 0.0, 0.0), **kwargs) -> AllocationProblem:
    return AllocationProblem(TIE, rotation(np.asarray(eta, dtype=float)), force, torque, 4.0,
                             3.5, **kwargs)


def single_problems() -> list[AllocationProblem]:
    """Twenty-odd problems, each solved by a new allocator."""
    rng = np.random.default_rng(20261217)
    out = []
    for k in range(16):
        eta = rng.uniform(-0.2, 0.2, 3) * np.array([1.0, 1.0, 10.0])
        force = np.array([*rng.uniform(-2.0, 2.0, 2), rng.uniform(20.0, 40.0)])
        torque = rng.uniform(-0.6, 0.6, 3)
        kwargs = {}
        if k % 4 == 1:
            kwargs["max_force"] = 14.0
        if k % 4 == 2:
            kwargs["tie_break"] = 0.01
        if k % 4 == 3:
            kwargs["active"] = np.array([True, True, True, False])
            torque = torque * 0.0
        out.append(_problem(force, torque, eta, **kwargs))
    out.append(_problem((0.0, 0.0, -5.0)))  # downward: the certificate
    out.append(_problem((0.0, 0.0, 29.43), (0.0, 0.0, 200.0), max_force=12.0))  # solver
    return out


def sequence() -> list[AllocationProblem]:
    """Sixty samples of a slowly varying loop, solved by one allocator in turn."""
    t = np.linspace(0.0, 4.0, 60)
    return [_problem((0.5 * np.sin(s), 0.4 * np.cos(s), 29.43 + 0.3 * np.sin(2 * s)),
                     (0.2 * np.sin(s), -0.1, 0.05 * np.cos(s)),
                     (0.05 * np.sin(s), 0.05 * np.cos(s), 0.1 * s), tie_break=0.01)
            for s in t]


def answers() -> dict[str, np.ndarray]:
    """``{spec-kind: forces (k, 4, 3)}`` and the statuses, for every spec and case."""
    out: dict[str, np.ndarray] = {}
    for spec in SPECS:
        cone = spec.split(",")[0].split("=")[1]
        single = [make_allocator(spec).solve(p) for p in single_problems()]
        alloc = make_allocator(spec)
        seq = [alloc.solve(p) for p in sequence()]
        for kind, results in (("single", single), ("sequence", seq)):
            out[f"{cone}_{kind}_forces"] = np.array([r.forces for r in results])
            out[f"{cone}_{kind}_status"] = np.array([str(r.status) for r in results])
    return out


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="rewrite the stored answers")
    args = parser.parse_args(argv)
    data = answers()
    if args.write:
        FILE.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(FILE, **data)
        print(f"wrote {FILE}")
    for key, value in data.items():
        print(key, value.shape)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
