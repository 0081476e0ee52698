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

import importlib
from typing import Any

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

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    # imported on first use, so that ``import`` of one module stays light
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
