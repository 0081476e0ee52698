"""dynamics: the physics of the load, the quad-rotors, the ropes and the wind (Sections 2, 5).

    from dynamics import CoupledSystem, ElasticRope, GaussianGust, PlantInput, SystemState
    plant = CoupledSystem(load, quad, tie_points, ElasticRope(20.0, 2000.0, 50.0),
                          wind=GaussianGust.paper())
    x_next = plant.step(t, x, dt, PlantInput(rotor_speeds_sq, rope_forces), substeps=2)

Depends on numpy only; knows nothing of allocation/, control/ or studies/.
"""

from .errors import GimbalLockError, ModelError
from .quadrotor import Quadrotor
from .rigid_body import (
    STANDARD_GRAVITY,
    RigidBody,
    UnphysicalInertiaWarning,
    principal_moments_physical,
    require_physical,
)
from .ropes import ElasticRope, IdealRope, Rope
from .rotations import (
    GIMBAL_TOLERANCE,
    body_rate_map,
    body_rate_map_inverse,
    check_gimbal,
    euler_from_rotation,
    rotation,
    skew,
    thrust_attitude,
    world_rate_map,
)
from .system import CoupledSystem, PlantInput, SystemState
from .wind import GaussianGust, NoWind, SteadyWind, SumOfWinds, Wind

__all__ = [
    "GIMBAL_TOLERANCE",
    "STANDARD_GRAVITY",
    "CoupledSystem",
    "ElasticRope",
    "GaussianGust",
    "GimbalLockError",
    "IdealRope",
    "ModelError",
    "NoWind",
    "PlantInput",
    "Quadrotor",
    "RigidBody",
    "Rope",
    "SteadyWind",
    "SumOfWinds",
    "SystemState",
    "UnphysicalInertiaWarning",
    "Wind",
    "body_rate_map",
    "body_rate_map_inverse",
    "check_gimbal",
    "euler_from_rotation",
    "principal_moments_physical",
    "require_physical",
    "rotation",
    "skew",
    "thrust_attitude",
    "world_rate_map",
]
