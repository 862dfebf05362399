"""Physics of the soft snake robot: the serpentine model and its pneumatic actuation."""

from ber_torchrl.envs.physics.pneumatic import (
    PeriodCurvature,
    PneumaticParams,
    path_biases,
    path_pressures,
    section_curvature,
    simulate_period,
    static_curvature,
)
from ber_torchrl.envs.physics.serpentine import (
    BodyParams,
    CurvatureField,
    FrictionParams,
    SerpentineTrajectory,
    body_points,
    body_polyline,
    mean_zero_antiderivative,
    sampled_curvature,
    simulate,
    tangent_angle,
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
    "sampled_curvature",
    "section_curvature",
    "simulate",
    "simulate_period",
    "static_curvature",
    "tangent_angle",
]
