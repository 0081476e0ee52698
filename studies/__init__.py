"""studies: scenarios, the closed-loop simulation, batches of runs, the failure science, plots
and the ``squadlift`` command line, one subpackage per concern.

========== =================================================================================
scenario/  the validated scenario tree (``Scenario``), its parameter sections, tie-point
           layouts and ``--set`` assignments
loop/      the closed loop of the paper's Figure 2 (``simulate``), its result object and the
           side-by-side comparison of allocators
batch/     many runs, resumable and in parallel: sweep specs, the worker, executors, manifests
failure/   the failure study and the survivability map
plots/     matplotlib figures drawn from saved tables
cli/       the ``squadlift`` command, one module per subcommand
========== =================================================================================

``errors`` (``ScenarioError``, ``DivergenceError``), ``files`` (atomic writes), ``exports``
(the subpackages' lazy re-exports) and ``location`` (a local path or any fsspec URL) are
shared by all of them; ``dataset`` (``read_study``) reads a whole study's time series as one
table. The most used names are re-exported here, imported on first use::

    from studies import Scenario, simulate
"""

from __future__ import annotations

from .exports import lazy_exports

_EXPORTS = {
    "Scenario": "studies.scenario",
    "simulate": "studies.loop",
    "SimulationResult": "studies.loop",
    "compare": "studies.loop",
    "run_sweep": "studies.batch",
    "run_failure_study": "studies.failure",
    "read_study": "studies.dataset",
}

# imported on first use, so that ``import`` of one module stays light
__getattr__, __all__ = lazy_exports(__name__, _EXPORTS)
