"""Physics of the soft snake robot: the serpentine model of Hu et al. split by equation
(``body``: Eqs. 3-5, ``friction``: Eq. 7, ``dynamics``: Eq. 8, ``integrate``: RK4 and its
stability), the pneumatic actuation on it (``pneumatic``) and the env's fused kernel."""

from ber_torchrl.envs.physics.body import (
    BodyParams,
    CurvatureField,
    body_points,
    body_polyline,
    mean_zero_antiderivative,
    tangent_angle,
)
from ber_torchrl.envs.physics.friction import FrictionParams
from ber_torchrl.envs.physics.integrate import SerpentineTrajectory, simulate
from ber_torchrl.envs.physics.pneumatic import (
    PeriodCurvature,
    PneumaticParams,
    path_biases,
    path_pressures,
    section_curvature,
    simulate_period,
    static_curvature,
)

__all__ = [
    "BodyParams",
    "CurvatureField",
    "FrictionParams",
    "PeriodCurvature",
    "PneumaticParams",
    "SerpentineTrajectory",
    "body_points",
    "body_polyline",
    "mean_zero_antiderivative",
    "path_biases",
    "path_pressures",
    "section_curvature",
    "simulate",
    "simulate_period",
    "static_curvature",
    "tangent_angle",
]
