"""The plant P of Figure 2 as the loop drives it (``LoopPlant``), with the scenario's failure
events as masks over time (``FailureSchedule``, ``failure_masks``): a cut rope transmits
nothing, a quad-rotor whose motors stopped gives no thrust, and after its detection delay a
failed agent is out of the allocation."""

from __future__ import annotations

import numpy as np

from dynamics.ropes import IdealRope
from dynamics.system import CoupledSystem, PlantInput

from ..scenario.model import Scenario


class FailureSchedule:
    """The scenario's failure events as masks over time: what the plant suffers (a cut rope
    transmits nothing, a quad-rotor whose motors stopped gives no thrust and pulls nothing,
    and with ``failure_response.release`` its rope is released at the detection) and which
    agents the allocator still counts on (after each event's detection delay)."""

    def __init__(self, scenario: Scenario):
        self.n = scenario.n
        self.events = tuple(scenario.failures)
        self.release = scenario.failure_response.uses("release")
        """A motor loss's rope is released at its detection (``failure_response.release``)."""
        self._last: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    def masks(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(rope_intact, motor_ok, active)`` ``(n,)`` bool at time ``t`` (read-only: the
        masks of the last time asked are kept, a sample asks several times)."""
        if self._last is not None and self._last[0] == t:
            return self._last[1]
        intact, motor, active = (np.ones(self.n, dtype=bool) for _ in range(3))
        for event in self.events:
            if t >= event.time:
                (intact if event.kind == "rope_cut" else motor)[event.agent] = False
            if t >= event.time + event.detection_delay:
                active[event.agent] = False
                if self.release and event.kind == "motor_loss":
                    intact[event.agent] = False  # released at the load: it falls clear
        for mask in (intact, motor, active):
            mask.setflags(write=False)
        self._last = (t, (intact, motor, active))
        return intact, motor, active

    def active(self, t: float) -> np.ndarray | None:
        """The agents in service for the allocation ``(n,)``, or ``None`` (no failures)."""
        return self.masks(t)[2] if self.events else None


def failure_masks(scenario: Scenario, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(rope_intact, motor_ok, active)`` ``(n,)`` at time ``t``: what the plant suffers and
    which agents the allocator still counts on (failed ones after their detection delay)."""
    return FailureSchedule(scenario).masks(t)


class LoopPlant:
    """The plant P of Figure 2 as the loop drives it: the coupled system with the failure
    schedule applied inside (cut ropes and stopped motors masked here, nowhere else).

    ``forces(t, x, allocated)`` is what the ropes apply to the load ``(n, 3)`` at state ``x``;
    ``step(t, x, dt, rotor_speeds_sq, allocated)`` advances one sample (RK4)."""

    def __init__(self, system: CoupledSystem, failures: FailureSchedule, substeps: int):
        self.system = system
        self.failures = failures
        self.substeps = substeps
        self.ideal = isinstance(system.rope, IdealRope)
        self._idle = np.zeros((system.n, 4))
        self._intact = not failures.events  # no masks to apply, ever

    def _masks(self, t: float) -> tuple[np.ndarray | None, np.ndarray | None]:
        if self._intact:
            return None, None
        intact, motor, _ = self.failures.masks(t)
        return intact, motor

    def forces(self, t: float, x: np.ndarray, allocated: np.ndarray) -> np.ndarray:
        """Force each rope applies to the load ``(n, 3)`` at ``t``, ``x``: ideal ropes transmit
        the allocated forces (nothing from a quad-rotor without motors, nothing through a
        cut rope), elastic ones their tension."""
        if self.ideal and self._intact:
            return allocated
        intact, motor = self._masks(t)
        if self.ideal:
            if motor is None:
                return allocated
            return allocated * (motor & intact)[:, None]
        return self.system.rope_forces(x, PlantInput(self._idle, None, intact, motor))

    def step(self, t: float, x: np.ndarray, dt: float, rotor_speeds_sq: np.ndarray,
             allocated: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The state ``(12 (n + 1),)`` at ``t + dt`` (RK4, ``CoupledSystem.advance``), into
        ``out`` when given."""
        if self._intact:
            return self.system.advance(t, x, dt, rotor_speeds_sq,
                                       allocated if self.ideal else None, None, None,
                                       self.substeps, out)
        intact, motor = self._masks(t)
        transmitted = None
        if self.ideal:  # ideal ropes transmit the allocated forces, none without motors
            transmitted = allocated if motor is None else allocated * motor[:, None]
        return self.system.advance(t, x, dt, rotor_speeds_sq, transmitted, intact, motor,
                                   self.substeps, out)


__all__ = ["FailureSchedule", "LoopPlant", "failure_masks"]
