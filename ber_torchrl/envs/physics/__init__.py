"""Physics of the soft snake robot: the serpentine model of Hu et al. split by equation
(``body``: Eqs. 3-5, ``friction``: Eq. 7, ``dynamics``: Eq. 8, ``integrate``: RK4 and its
stability), the pneumatic actuation on it (``pneumatic``) and the env's fused kernel.

The names load on first use (``ber_torchrl.lazy``), so that ``params`` stays torch-free.
"""

from ber_torchrl.lazy import lazy_exports

_EXPORTS = {
    "BodyParams": "ber_torchrl.envs.physics.body",
    "CurvatureField": "ber_torchrl.envs.physics.body",
    "body_points": "ber_torchrl.envs.physics.body",
    "body_polyline": "ber_torchrl.envs.physics.body",
    "mean_zero_antiderivative": "ber_torchrl.envs.physics.body",
    "tangent_angle": "ber_torchrl.envs.physics.body",
    "FrictionParams": "ber_torchrl.envs.physics.friction",
    "SerpentineTrajectory": "ber_torchrl.envs.physics.integrate",
    "simulate": "ber_torchrl.envs.physics.integrate",
    "PeriodCurvature": "ber_torchrl.envs.physics.pneumatic",
    "PneumaticParams": "ber_torchrl.envs.physics.pneumatic",
    "path_biases": "ber_torchrl.envs.physics.pneumatic",
    "path_pressures": "ber_torchrl.envs.physics.pneumatic",
    "section_curvature": "ber_torchrl.envs.physics.pneumatic",
    "simulate_period": "ber_torchrl.envs.physics.pneumatic",
    "static_curvature": "ber_torchrl.envs.physics.pneumatic",
}
__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
