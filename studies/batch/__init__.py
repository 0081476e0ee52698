"""Many runs of the closed loop, resumable and in parallel.

============================== ==============================================================
``studies.batch.spec``          sweep specs (``SweepSpec``)
``studies.batch.distributions`` a sweep's random draws (``Uniform``, ``Choice``)
``studies.batch.spec_base``     what every study spec shares: TOML, base scenario, folder
                                name, size limit, dotted-field checks
``studies.batch.tasks``         the run tasks specs expand to (``RunTask``, ``run_id``)
``studies.batch.runner``        ``run_batch``: the one resumable loop of sweeps and failure
                                studies
``studies.batch.store``         ``FolderStore``: a batch's folder, its lock, markers, tables
``studies.batch.worker``        one run where the work is; its completion marker
``studies.batch.executors``     serial, local-process and dask.distributed executors
``studies.batch.sweep``         ``run_sweep``: the resumable sweep and its summary table
``studies.batch.manifest``      ``manifest.json``: what produced a result folder
============================== =============================================================="""

from __future__ import annotations

from ..exports import lazy_exports

_EXPORTS = {
    "run_sweep": ".sweep",
    "load_summary": ".sweep",
    "SweepResult": ".sweep",
    "SweepSpec": ".spec",
    "RunTask": ".tasks",
    "make_executor": ".executors",
}

# imported on first use, so that ``import`` of one module stays light
__getattr__, __all__ = lazy_exports(__name__, _EXPORTS)
