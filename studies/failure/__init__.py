"""The failure science: agents fail mid-maneuver; which failures stay feasible.

====================================== ======================================================
``studies.failure.spec``               the failure study's spec (``FailureSpec``, from TOML)
``studies.failure.choices``            the rope models, force limits and responses it crosses
``studies.failure.metrics``            one run's failure metrics, recovery and outcome
                                       (``failure_metrics``, ``RecoverySettings``)
``studies.failure.study``              running the study (``run_failure_study``, ``failure.csv``)
``studies.failure.survivability_grid`` where the map looks (``SurvivabilityGrid``, its points)
                                       and the failure sets
``studies.failure.survivability_map``  the survivability map (``survivability``)
====================================== ======================================================"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "FailureSpec": ".spec",
    "RecoverySettings": ".metrics",
    "FailureResult": ".study",
    "run_failure_study": ".study",
    "load_failure_table": ".study",
    "failure_metrics": ".metrics",
    "gust_error_bound": ".metrics",
    "FAILURE_COLUMNS": ".metrics",
    "CSV": ".study",
    "METRICS_FILE": ".study",
    "SurvivabilityGrid": ".survivability_grid",
    "survivability": ".survivability_map",
    "load_survivability": ".survivability_map",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # imported on first use, so that ``import`` of one module stays light
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
