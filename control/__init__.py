"""control: load tracking (6)-(9), quad-rotor tracking (23)-(32) and the adaptive element.

    from control import Helix, LoadController, LoadGains, CommandGenerator, QuadController
    reference = Helix(radius=5, angular_rate=0.1, climb_rate=0.1, start_height=10)(t)
    wrench = LoadController(load_model, gains).wrench(xi, eta, xi_dot, eta_dot, reference)
    ...  # allocate wrench.force, wrench.torque (world) -> rope forces F (n, 3)
    refs = generator.update(xi, rotation(eta), F)            # (16) + command filter
    command = quads.update(pos, att, vel, rates, refs, F, yaw)  # rotor speeds squared (n, 4)

Depends on numpy, scipy and dynamics/ only.
"""

from .adaptive import (
    AdaptiveBank,
    AdaptiveElement,
    AdaptiveParams,
    error_dynamics_matrix,
    lyapunov_matrix,
)
from .command import (
    DEFAULT_SLACK_FORCE,
    CommandFilter,
    CommandGenerator,
    FilteredCommand,
    FilterSpec,
    quad_references,
    rope_directions,
)
from .load import LoadCommand, LoadController, LoadGains, gain_vector
from .quad import (
    ATTITUDE_ADAPTIVE,
    DEFAULT_ATTITUDE_FILTER,
    POSITION_ADAPTIVE,
    QuadCommand,
    QuadController,
    QuadGains,
    ThrustEnvelope,
)
from .trajectory import Helix, LoadReference

__all__ = [
    "ATTITUDE_ADAPTIVE",
    "DEFAULT_ATTITUDE_FILTER",
    "DEFAULT_SLACK_FORCE",
    "POSITION_ADAPTIVE",
    "AdaptiveBank",
    "AdaptiveElement",
    "AdaptiveParams",
    "CommandFilter",
    "CommandGenerator",
    "FilterSpec",
    "FilteredCommand",
    "Helix",
    "LoadCommand",
    "LoadController",
    "LoadGains",
    "LoadReference",
    "QuadCommand",
    "QuadController",
    "QuadGains",
    "ThrustEnvelope",
    "error_dynamics_matrix",
    "gain_vector",
    "lyapunov_matrix",
    "quad_references",
    "rope_directions",
]
