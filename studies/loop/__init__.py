"""The closed loop of the paper's Figure 2 and what it returns.

============================ ================================================================
``studies.loop.closed_loop`` ``simulate(scenario, allocator)`` and the ``ClosedLoop`` it steps
``studies.loop.plant``       the plant as the loop drives it, with the failures applied inside
``studies.loop.models``      the quad-rotor models, envelope and adaptive parameters it builds
``studies.loop.timer``       ``StageTimer``: each stage of each sample timed
``studies.loop.result``      ``SimulationResult`` (time series, summary metrics, files)
``studies.loop.comparison``  several allocators in the same loop, side by side (``compare``)
``studies.loop.allocators``  a study's allocator list, checked
============================ ================================================================"""

from __future__ import annotations

from ..exports import lazy_exports

_EXPORTS = {
    "simulate": ".closed_loop",
    "ClosedLoop": ".closed_loop",
    "SimulationResult": ".result",
    "SimulationLog": ".result",
    "compare": ".comparison",
    "Comparison": ".comparison",
    "DEFAULT_ALLOCATORS": ".comparison",
}

# imported on first use, so that ``import`` of one module stays light
__getattr__, __all__ = lazy_exports(__name__, _EXPORTS)
