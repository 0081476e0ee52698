"""Figures as matplotlib PNGs, drawn from saved tables (so they can be redrawn without simulating).

========================== ==================================================================
``studies.plots.run``       one run and a comparison of allocators
``studies.plots.sweep``     a sweep's summary table
``studies.plots.failure``   the failure study and the survivability map
``studies.plots.recording`` a saved run as scene geometry (``read_run``, ``Recording``)
``studies.plots.animation`` GIF / MP4 animations of a saved run (``animate``)
``studies.plots.viewer``    the interactive HTML view of saved runs (``view``, ``write_view``)
========================== =================================================================="""

from __future__ import annotations

from ..exports import lazy_exports

_EXPORTS = {
    "write_run_figures": ".run",
    "write_comparison_figures": ".run",
    "write_sweep_figures": ".sweep",
    "write_failure_figures": ".failure",
    "write_survivability_figures": ".failure",
    "read_run": ".recording",
    "Recording": ".recording",
    "animate": ".animation",
    "view": ".viewer",
    "write_view": ".viewer",
}

# imported on first use, so that ``import`` of one module stays light
__getattr__, __all__ = lazy_exports(__name__, _EXPORTS)
