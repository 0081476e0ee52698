"""What one sample of the closed loop produced: the record ``SimulationLog.record`` takes."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from allocation import Allocation
from control import FilteredCommand
from control.load import LoadCommand
from control.quad import QuadCommand
from control.trajectory import LoadReference


@dataclass(slots=True)
class Sample:
    """What one sample of the loop produced (``SimulationLog.record`` takes it).

    ``x`` the state at ``t`` ``(12 (n + 1),)``; ``reference`` the load's; ``wrench`` the load
    controller's command (6)-(9); ``allocation`` the allocator's answer; ``forces`` the rope
    forces the loop flew ``(n, 3)`` (the allocation, its fallback, after the force lag);
    ``references`` the filtered quad-rotor references and ``points`` the raw (16) points
    ``(n, 3)``; ``applied`` the forces the ropes applied to the load ``(n, 3)``; ``quad`` the
    quad-rotor controller's command; ``active`` the agents the allocator counted on
    ``(n,)`` or ``None``; ``weights`` the adaptive elements' ``(|W_xi| (n,), |W_eta| (n,),
    W_xi[0], W_eta[0])`` after this sample's learning step.
    """

    k: int
    t: float
    x: np.ndarray
    reference: LoadReference
    wrench: LoadCommand
    allocation: Allocation
    forces: np.ndarray
    references: FilteredCommand
    points: np.ndarray
    applied: np.ndarray
    quad: QuadCommand
    active: np.ndarray | None
    weights: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]
    transition: bool = False
    """Whether the command generator flew a failure transition this sample."""


__all__ = ["Sample"]
