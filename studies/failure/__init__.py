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

from ..exports import lazy_exports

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

# imported on first use, so that ``import`` of one module stays light
__getattr__, __all__ = lazy_exports(__name__, _EXPORTS)
