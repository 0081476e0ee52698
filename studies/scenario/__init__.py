"""The scenario: every parameter of a simulation in one validated tree of frozen sections.

================================= ===========================================================
``studies.scenario.model``        ``Scenario`` and its sections (allocation, control, ...)
``studies.scenario.physical``     the physical sections (load, quad, rope, trajectory, wind)
``studies.scenario.checks``       run size, tie points outside the sphere
``studies.scenario.params``       the validated-section mechanism (``Section``, ``param``)
``studies.scenario.layouts``      tie-point layouts (``rectangle``, ``ellipse``)
``studies.scenario.assignments``  ``--set KEY=VALUE`` parsing
================================= ===========================================================
"""

from .model import (
    BOX_INERTIA,
    PAPER_TIE_POINTS,
    AdaptiveSection,
    AllocationSection,
    FailureEvent,
    LoadControlSection,
    LoadSection,
    ModelSection,
    QuadControlSection,
    QuadSection,
    RopeSection,
    Scenario,
    SimulationSection,
    TrajectorySection,
    WindSection,
)

__all__ = [
    "BOX_INERTIA", "PAPER_TIE_POINTS", "AdaptiveSection", "AllocationSection", "FailureEvent",
    "LoadControlSection", "LoadSection", "ModelSection", "QuadControlSection", "QuadSection",
    "RopeSection", "Scenario", "SimulationSection", "TrajectorySection", "WindSection",
]
