"""The physical sections of a scenario: the load (``LoadSection``, its tie points), the
quad-rotors (``QuadSection``), the ropes (``RopeSection``), the reference trajectory
(``TrajectorySection``) and the wind (``WindSection``); ``studies.scenario.model`` holds the
rest of the tree and ``Scenario``."""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from ..errors import ScenarioError
from . import layouts
from .params import Section, param

PAPER_TIE_POINTS = ((2.0, 1.0, 0.2), (2.0, -1.0, 0.2), (-2.0, -1.0, 0.2), (-2.0, 1.0, 0.2))
BOX_INERTIA = (1.04, 4.04, 5.0)
"""A physical alternative to the paper's diag(1, 2, 4): a 3 kg plate 4 m x 2 m x 0.4 m
(the tie-point rectangle), I = m (b^2 + c^2) / 12 per axis."""


@dataclasses.dataclass(frozen=True)
class LoadSection(Section):
    SECTION = "load"
    mass: float = param(3.0, above=0.0, max=1e6, why="paper Section 7: m = 3 kg")
    inertia: tuple[float, float, float] = param(
        (1.0, 2.0, 4.0), above=0.0,
        why="paper: J = diag(1, 2, 4); breaks the triangle inequality (NOTES 6), so the models "
            "warn; BOX_INERTIA is a physical alternative")
    layout: Literal["points", "rectangle", "ellipse"] = param(
        "points", why="'points': the tie_points below; 'rectangle' / 'ellipse': count points "
                      "on a size[0] x size[1] rectangle or ellipse at height (redundancy studies)")
    tie_points: tuple[tuple[float, float, float], ...] = param(
        PAPER_TIE_POINTS, why="paper: p1..p4 in body coordinates (m)")
    count: int = param(4, min=1, why="ropes of a 'rectangle' or 'ellipse' layout")
    size: tuple[float, float] = param((4.0, 2.0), above=0.0,
                                      why="the paper's 4 m x 2 m tie-point rectangle")
    height: float = param(0.2, why="paper: tie points 0.2 m above the centre of mass")

    def validate(self) -> None:
        if len(self.tie_points) < 1:
            raise ScenarioError("load.tie_points", self.tie_points, "needs at least one point")

    def tie_point_array(self) -> np.ndarray:
        """The tie points ``(n, 3)`` in body coordinates, from ``layout``."""
        if self.layout == "points":
            return np.array(self.tie_points, dtype=float)
        make = layouts.rectangle if self.layout == "rectangle" else layouts.ellipse
        return make(self.count, self.size[0], self.size[1], self.height)


@dataclasses.dataclass(frozen=True)
class QuadSection(Section):
    SECTION = "quad"
    mass: float = param(2.0, above=0.0, why="paper: m_q = 2 kg")
    inertia: tuple[float, float, float] = param((0.5, 0.5, 0.2), above=0.0,
                                                why="paper: J_q = diag(0.5, 0.5, 0.2)")
    arm_length: float = param(
        0.6, above=0.0, why="not given: 0.6 m, so that the paper's large J_q = 0.5 kg m^2 gets "
                            "~16 rad/s^2 of roll/pitch authority at hover")
    thrust_factor: float = param(3e-5, above=0.0,
                                 why="not given: B_o = 3e-5 N s^2, hover near 480 rad/s")
    drag_factor: float = param(1.5e-6, above=0.0,
                               why="not given: D_o = 1.5e-6 N m s^2, D_o/B_o = 0.05 m")
    max_rotor_speed: float = param(816.0, above=0.0,
                                   why="not given: 816 rad/s, max thrust 80 N = 2.9 x (weight "
                                       "+ nominal rope pull)")


@dataclasses.dataclass(frozen=True)
class RopeSection(Section):
    SECTION = "rope"
    model: Literal["ideal", "elastic"] = param(
        "ideal", why="paper: ideal ropes (the load receives the allocated forces)")
    length: float = param(20.0, above=0.0, why="paper: l_i = 20 m (elastic: the rest length)")
    stiffness: float = param(100.0, above=0.0,
                             why="not given (elastic only): 100 N/m, 8 N stretches 8 cm")
    damping: float = param(10.0, min=0.0,
                           why="not given (elastic only): 10 N s/m, 0.35 of critical for a 2 kg "
                               "quad on 100 N/m")


@dataclasses.dataclass(frozen=True)
class TrajectorySection(Section):
    SECTION = "trajectory"
    radius: float = param(10.0, min=0.0, why="not given: helix radius rho = 10 m")
    angular_rate: float = param(0.1, why="paper: Omega = 0.1 rad/s")
    climb_rate: float = param(0.1, why="paper: V_c = 0.1 m/s")
    start_height: float = param(10.0, why="not given: h_o = 10 m (no ground in the model)")


@dataclasses.dataclass(frozen=True)
class WindSection(Section):
    SECTION = "wind"
    enabled: bool = param(True, why="paper: gusts on x, y, z during the maneuver")
    amplitude: tuple[float, float, float] = param((2.0, 2.0, 2.0), why="paper (49): rho = 2 N")
    centre: tuple[float, float, float] = param((25.0, 35.0, 40.0), why="paper (49): t_c (s)")
    width: tuple[float, float, float] = param((2.0, 2.0, 2.0), above=0.0,
                                              why="paper (49): sigma = 2 s")
    on_load: bool = param(True, why="NOTES 6: the gust acts on the load")
    on_quads: bool = param(True, why="NOTES 6: ... and on each quad-rotor")


__all__ = ["BOX_INERTIA", "PAPER_TIE_POINTS", "LoadSection", "QuadSection", "RopeSection",
           "TrajectorySection", "WindSection"]
