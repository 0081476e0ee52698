"""The public fallbacks of the two places where allocation/ calls private solver internals:
scipy's compiled SLSQP step (``scipy.optimize._slsqplib``) and the solver object inside
``osqp.OSQP``. Each test takes the private path away and checks the allocator still
answers, with the public path's answer."""

from __future__ import annotations

import importlib
import sys

import numpy as np
import osqp
import pytest

import allocation.qp_osqp as qp_osqp
import allocation.sqp_driver as sqp_driver
from allocation import make_allocator
from allocation.sqp_driver import SLSQPDriver
from allocation.sqp_layout import RopeLayout
from allocation.sqp_program import RopeProgram
from allocation.sqp_start import cone_start
from tests.strategies import LOAD_WEIGHT, paper_problem


def slowly_varying(count: int) -> list:
    """``count`` paper problems 0.02 s apart along a slow tilt and wrench."""
    return [paper_problem(force=(0.5 * np.sin(0.7 * t), 0.4 * np.cos(0.5 * t),
                                 LOAD_WEIGHT + 0.5 * np.sin(t)),
                          torque=(0.2 * np.sin(0.4 * t), 0.2 * np.cos(0.6 * t), 0.0),
                          eta=(0.05 * np.sin(0.5 * t), 0.04 * np.sin(0.3 * t + 1), 0.1 * t))
            for t in 0.02 * np.arange(count)]


def _program():
    problem = slowly_varying(1)[0]
    layout = RopeLayout.of(problem)
    program = RopeProgram(problem, layout, 1e-3)
    return problem, layout, program, program.scale_at(cone_start(problem, program, 0.1))


def test_a_changed_private_slsqp_signature_switches_the_driver_to_minimize(monkeypatch):
    problem, layout, program, y0 = _program()
    public = SLSQPDriver(layout.nv, layout.meq, layout.mineq, direct=False).run(
        program, y0, -program.free, program.free, 1e-8, 100)

    def changed(*args, **kwargs):
        raise TypeError("slsqp() takes 3 positional arguments")

    monkeypatch.setattr(sqp_driver, "_slsqp_step", changed)
    monkeypatch.setattr(sqp_driver, "DIRECT_AVAILABLE", True)
    driver = SLSQPDriver(layout.nv, layout.meq, layout.mineq, direct=True)
    run = driver.run(program, y0, -program.free, program.free, 1e-8, 100)
    assert not driver.direct
    assert run.mode == public.mode == 0
    np.testing.assert_allclose(run.x, public.x, atol=1e-12)
    assert make_allocator("sqp").solve(problem).status.found


def test_without_the_private_slsqp_module_the_sqp_allocator_uses_minimize(monkeypatch):
    problem = slowly_varying(1)[0]
    expected = make_allocator("sqp").solve(problem)
    monkeypatch.setitem(sys.modules, "scipy.optimize._slsqplib", None)  # ImportError
    try:
        importlib.reload(sqp_driver)
        assert not sqp_driver.DIRECT_AVAILABLE
        assert not SLSQPDriver(3, 1, 0, direct=True).direct
        got = make_allocator("sqp").solve(problem)
        assert got.status.found
        np.testing.assert_allclose(got.forces, expected.forces, atol=1e-6)
    finally:
        monkeypatch.undo()
        importlib.reload(sqp_driver)
    assert sqp_driver.DIRECT_AVAILABLE == (importlib.util.find_spec(
        "scipy.optimize._slsqplib") is not None)


class _HiddenSolver(osqp.OSQP):
    """``osqp.OSQP`` whose wrapped solver object is invisible to ``allocation.qp_osqp`` (as
    when a release renames it), while OSQP's own methods still reach it."""

    def __getattribute__(self, name):
        if name == "_solver" and sys._getframe(1).f_globals.get("__name__") == qp_osqp.__name__:
            raise AttributeError(name)
        return super().__getattribute__(name)


@pytest.mark.parametrize("spec", ["qp", "qp:backend=osqp,cap=tent"])
def test_without_the_private_osqp_solver_the_public_update_is_used(monkeypatch, spec):
    problems = slowly_varying(5)
    expected = [make_allocator(spec).solve(p) for p in problems]
    monkeypatch.setattr(qp_osqp.osqp, "OSQP", _HiddenSolver)
    allocator = make_allocator(spec)
    got = [allocator.solve(p) for p in problems]
    assert allocator.setups == 1
    assert not allocator._backend._workspace.direct  # the public path was taken
    for one, two in zip(got, expected, strict=True):
        assert one.status is two.status
        np.testing.assert_allclose(one.forces, two.forces, atol=1e-5)
