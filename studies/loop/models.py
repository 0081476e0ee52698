"""The models ``ClosedLoop.build`` makes of a scenario's sections besides the ones it builds
inline: the quad-rotors (``quadrotor``), their thrust envelope (``thrust_envelope``), the
adaptive elements' parameters (``adaptive_params``), and the one-line warning for an
unphysical load inertia (``warn_unphysical_inertia``); and the survivors' acceleration budget
of a failure transition (``transition_budget``)."""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

from control import AdaptiveParams
from control.envelope import horizontal_budget
from control.quad import ThrustEnvelope
from dynamics.quadrotor import Quadrotor
from dynamics.rigid_body import UnphysicalInertiaWarning

from ..scenario.model import FailureResponseSection, Scenario


def quadrotor(s: Scenario, mass_scale: float, inertia_scale: float, name: str) -> Quadrotor:
    q = s.quad
    return Quadrotor(q.mass * mass_scale, np.diag(q.inertia) * inertia_scale, q.arm_length,
                     q.thrust_factor, q.drag_factor, q.max_rotor_speed, name=name)


def thrust_envelope(s: Scenario, model: Quadrotor) -> ThrustEnvelope:
    """The thrust envelope of ``failure_response.envelope``: tilt ``quad_control.max_tilt``
    (less ``tilt_margin``) and the rotors' total thrust less ``allocation.thrust_reserve``
    (kept for the attitude loop: at full thrust the desaturation has no torque left and the
    attitude drifts); without it, the controller's safety clamp (60 degrees)."""
    if not s.failure_response.uses("envelope"):
        return ThrustEnvelope()
    qc = s.quad_control
    tilt = max(qc.max_tilt - s.failure_response.tilt_margin, 0.5 * qc.max_tilt)
    top = (1.0 - s.allocation.thrust_reserve) * model.max_thrust  # the rest: attitude
    return ThrustEnvelope(max_tilt=tilt, max_thrust=top, max_tilt_rate=qc.max_tilt_rate,
                          max_position_error=qc.max_position_error)


def adaptive_params(s: Scenario) -> tuple[AdaptiveParams, AdaptiveParams]:
    a = s.adaptive
    common = dict(enabled=a.enabled, hidden=a.hidden, alpha=a.alpha, gamma_w=a.gamma_w,
                  gamma_v=a.gamma_v, kappa=a.kappa, initial_weight_scale=a.initial_weight_scale)
    position = AdaptiveParams(**common, lyapunov_q=a.position_q,
                              input_scales=a.position_input_scales, seed=s.simulation.seed)
    attitude = AdaptiveParams(**common, lyapunov_q=a.attitude_q,
                              input_scales=a.attitude_input_scales, seed=s.simulation.seed + 1)
    return position, attitude


@functools.cache
def warn_unphysical_inertia(inertia: tuple[float, ...]) -> None:
    """One ``UnphysicalInertiaWarning`` line per process and inertia, however many loops are
    built (a sweep builds one per run, in every worker)."""
    warnings.warn_explicit(
        f"load.inertia {list(inertia)} breaks the triangle inequality (no real body has it; "
        "studies.scenario.BOX_INERTIA is a physical alternative); simulating anyway",
        UnphysicalInertiaWarning, filename="squadlift", lineno=0)


__all__ = ["adaptive_params", "quadrotor", "thrust_envelope", "warn_unphysical_inertia"]


def transition_budget(response: FailureResponseSection, envelope: ThrustEnvelope,
                      quad: Quadrotor, forces: np.ndarray) -> np.ndarray:
    """Each survivor's acceleration budget (m/s^2) ``(n,)`` for a failure transition: the
    ``transition_budget`` share of its horizontal room inside ``envelope`` while the
    quad-rotor model ``quad`` holds ``forces`` ``(n, 3)``, at least ``min_budget``."""
    room = horizontal_budget(quad.mass * quad.gravity, forces[:, 2],
                             np.hypot(forces[:, 0], forces[:, 1]), quad.mass,
                             math.tan(envelope.max_tilt), envelope.max_thrust)
    return np.maximum(response.transition_budget * room, response.min_budget)
